// amrg-cat A.amrg B.amrg ... -o ALL.amrg [--force] [-q|-v]
//
// Joins .amrg files whose frames follow each other (chunks encoded with
// amrg-encode --frames A:B) into one, without re-encoding: the result
// decodes as the parts do one after another. docs/CHUNKS.md.
#include <algorithm>
#include <cstdio>

#include "amrg/io.h"
#include "amrg/join.h"
#include "cli_common.h"

int main(int argc, char** argv) {
  using namespace amrg;
  CLI::App app{"amrg-cat: join .amrg files of consecutive frames into one, without re-encoding"};
  cli::CommonOptions common;
  cli::AddCommonOptions(app, &common);
  std::vector<std::string> inputs;
  std::string output;
  app.add_option("INPUTS", inputs, "the .amrg files, in frame order")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--output", output, "output .amrg file")->required();

  return cli::RunTool(argc, argv, app, [&]() -> Status {
    AMRG_RETURN_IF_ERROR(cli::CheckOutputPath(output, common.force));
    cli::Timer timer;
    JoinReport report;
    AMRG_ASSIGN_OR_RETURN(std::string bytes, JoinFiles(inputs, DecodeBudget::FormatLimits(), &report));
    AMRG_RETURN_IF_ERROR(WriteFileAtomic(output, bytes));
    std::printf("%s: %zu files joined: frames %u..%u of the sequence (%u frames), %zu segments, %zu bytes, %.2f s\n",
                output.c_str(), inputs.size(), report.first_frame,
                report.first_frame + std::max(report.frame_count, 1u) - 1, report.frame_count, report.segments,
                bytes.size(), timer.Seconds());
    return Status::Ok();
  });
}
