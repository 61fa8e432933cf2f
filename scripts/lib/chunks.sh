# shellcheck shell=bash
# Shared by scripts/encode-parallel.sh and scripts/slurm/submit.sh (sourced):
# what a chunked encode must know before any encoder runs.

# count_frames DIR: prints how many frames amrg-encode sees in DIR, the shell
# twin of ListFrames (src/io_sequence.cpp), since --frames A:B is over its
# frames. A frame is a directory entry whose name does not start with '.',
# ends in .obj, .ply, .obj.gz or .ply.gz (ASCII case-insensitive:
# EndsWithNoCase) and is a regular file after following links
# (directory_entry::is_regular_file: a dangling or looping link is not). No
# mesh file, or OBJ and PLY mixed, is refused as ListFrames refuses it. Only
# the count: the order is the encoder's business. tests/slurm/check.sh holds
# this count against the encoder's on a directory of awkward names.
# A subshell, so that its locale and shell options stay its own.
count_frames() (
  local dir="$1" path obj=0 ply=0
  [ -e "$dir" ] || { echo "error: $dir: no such directory" >&2; return 2; }
  [ -d "$dir" ] || { echo "error: $dir: not a directory" >&2; return 2; }
  [ -r "$dir" ] && [ -x "$dir" ] || { echo "error: $dir: cannot list (permission denied)" >&2; return 1; }
  # C locale: case folding is ASCII only and '*' matches any bytes, as in the
  # C++ code. A glob rather than find: [ -f ] is simply false on a looping
  # link, where find -L stops with an error.
  LC_ALL=C
  shopt -s nullglob nocasematch
  for path in "$dir"/*; do  # '*' leaves out names that start with '.'
    [ -f "$path" ] || continue
    case "$path" in
      *.obj | *.obj.gz) obj=$((obj + 1)) ;;
      *.ply | *.ply.gz) ply=$((ply + 1)) ;;
    esac
  done
  if [ "$obj" = 0 ] && [ "$ply" = 0 ]; then
    echo "error: $dir: no mesh files (.obj, .ply, .obj.gz, .ply.gz)" >&2; return 2
  fi
  if [ "$obj" != 0 ] && [ "$ply" != 0 ]; then
    echo "error: $dir: mixes $obj OBJ and $ply PLY files; a sequence has one format" >&2; return 2
  fi
  echo $((obj + ply))
)

# check_encode_args ARG...: refuses the amrg-encode options that the chunked
# scripts set per chunk (the range, the interval, the output, the threads) or
# that would make every chunk write the same file (--report, --gltf: they
# belong to a one-process encode).
check_encode_args() {
  local a
  for a in "$@"; do
    case "$a" in
      -o | --output | --output=* | --frames | --frames=* | --segment-every | --segment-every=* | \
        --threads | --threads=* | --report | --report=* | --gltf | --gltf=*)
        echo "error: amrg-encode $a: set per chunk by this script, or one file per process (give it to a one-process encode)" >&2
        return 2 ;;
    esac
  done
}

die() { echo "error: $1" >&2; exit "${2:-2}"; }

# check_chunk_job CHUNK BUILD OUT FORCE [AMRG_ENCODE_ARGS...]: what both
# drivers check before any work: CHUNK a positive number of frames, the
# encoder options allowed, amrg-encode and amrg-cat built in BUILD, OUT free
# (unless FORCE is --force; amrg-cat would refuse too, but only after the
# whole encode) in an existing directory.
check_chunk_job() {
  local chunk="$1" build="$2" out="$3" force="$4" tool
  shift 4
  [[ "$chunk" =~ ^[1-9][0-9]*$ ]] || die "--chunk $chunk: expected a positive number of frames"
  check_encode_args "$@"
  for tool in amrg-encode amrg-cat; do
    [ -x "$build/$tool" ] || die "$build/$tool not built (--build DIR or AMRG_BUILD)"
  done
  [ ! -e "$out" ] || [ "$force" = --force ] || die "$out exists (--force to overwrite)"
  [ -d "$(dirname "$out")" ] || die "$(dirname "$out"): no such directory"
}
