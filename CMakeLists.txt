cmake_minimum_required(VERSION 3.20)
project(amrg VERSION 0.1.0 LANGUAGES CXX)

# amrg: 3D-video codec built on the augmented multiresolution Reeb graph.
# Sources are globbed per directory so that each pipeline stage is one file
# in src/, one tool per file in tools/, one test file per stage in tests/.

option(AMRG_BUILD_TESTS "Build the unit tests" ON)
option(AMRG_BUILD_BENCH "Build the benchmarks" ON)
option(AMRG_BUILD_TOOLS "Build the command-line tools" ON)
option(AMRG_WERROR "Treat warnings as errors" OFF)
option(AMRG_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(cmake/amrg_warnings.cmake)
include(cmake/amrg_sanitizers.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)
find_package(ZLIB REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(draco REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(PkgConfig REQUIRED)
# OpenImageIO's CMake config on Debian 12 is broken (names /usr/bin/iconvert
# and /usr/include/opencv4): take it through pkg-config instead.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

file(GLOB AMRG_LIB_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(amrg STATIC ${AMRG_LIB_SOURCES})
target_include_directories(amrg PUBLIC ${PROJECT_SOURCE_DIR}/include
                                PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(amrg PUBLIC _USE_MATH_DEFINES)
# The decoded bits must not depend on the compiler's choice to fuse a
# multiply and an add (GCC does for C++ wherever FMA is enabled, as in the
# skin diffusion's AVX clones): every operation rounds on its own.
target_compile_options(amrg PRIVATE -ffp-contract=off)
target_link_libraries(amrg
  PUBLIC Eigen3::Eigen
  PRIVATE OpenMeshCore ZLIB::ZLIB TBB::tbb nlohmann_json::nlohmann_json
          draco::draco TinyGLTF::TinyGLTF ${CMAKE_DL_LIBS} amrg_warnings)
# OpenImageIO only in a plugin that src/io_texture.cpp opens on first use
# (loading its ~265 libraries costs a process 0.4 s and 125 MB): next to the
# tools, or found through AMRG_PLUGIN_DIR.
add_library(amrg_oiio MODULE ${PROJECT_SOURCE_DIR}/src/plugins/oiio_texture.cpp)
target_include_directories(amrg_oiio PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(amrg_oiio PRIVATE PkgConfig::OIIO amrg_warnings)
set_target_properties(amrg_oiio PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_compile_definitions(amrg PRIVATE AMRG_PLUGIN_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(amrg amrg_oiio)
if(AMRG_SANITIZE)
  # LeakSanitizer's tracer crashed (SIGSEGV, 1 run in 2) scanning a process
  # that had opened OpenImageIO with dlopen; linking OpenImageIO instead cost
  # every sanitized process 0.7 s of start-up (267 libraries). So the plugin
  # stays, and src/io_texture.cpp runs the process's leak check just before
  # it opens the plugin (AMRG_LEAK_CHECK_BEFORE_PLUGIN).
  target_compile_definitions(amrg PRIVATE AMRG_LEAK_CHECK_BEFORE_PLUGIN=1)
endif()

if(AMRG_BUILD_TOOLS)
  find_package(CLI11 REQUIRED)
  file(GLOB AMRG_TOOL_SUPPORT CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/cli_*.cpp)
  if(NOT AMRG_TOOL_SUPPORT)
    set(AMRG_TOOL_SUPPORT ${PROJECT_SOURCE_DIR}/src/status.cpp)
  endif()
  add_library(amrg_cli STATIC ${AMRG_TOOL_SUPPORT})
  target_link_libraries(amrg_cli PUBLIC amrg CLI11::CLI11 nlohmann_json::nlohmann_json
                                 PRIVATE amrg_warnings)
  target_include_directories(amrg_cli PUBLIC ${PROJECT_SOURCE_DIR}/tools)
  file(GLOB AMRG_TOOL_MAINS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/amrg_*.cpp)
  foreach(main ${AMRG_TOOL_MAINS})
    get_filename_component(name ${main} NAME_WE)
    string(REPLACE "_" "-" exe ${name})
    add_executable(${exe} ${main})
    target_link_libraries(${exe} PRIVATE amrg_cli amrg_warnings)
  endforeach()
endif()

if(AMRG_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB AMRG_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*.cpp)
  if(NOT AMRG_TEST_SOURCES)
    message(FATAL_ERROR "no tests found under tests/")
  endif()
  add_executable(amrg_tests ${AMRG_TEST_SOURCES})
  target_link_libraries(amrg_tests PRIVATE amrg GTest::gtest_main nlohmann_json::nlohmann_json
                                           ZLIB::ZLIB TinyGLTF::TinyGLTF amrg_warnings)
  target_include_directories(amrg_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(amrg_tests PRIVATE
    AMRG_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    AMRG_TOOLS_DIR="${CMAKE_BINARY_DIR}"
    AMRG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  include(GoogleTest)
  gtest_discover_tests(amrg_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

if(AMRG_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB AMRG_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(src ${AMRG_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE amrg benchmark::benchmark amrg_warnings)
    if(TARGET amrg_cli)  # the tools' allocator settings (bench/tool_allocator.cpp)
      target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/bench/tool_allocator.cpp)
      target_link_libraries(${name} PRIVATE amrg_cli)
    endif()
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)  # a stage measured alone
    target_compile_definitions(${name} PRIVATE
      AMRG_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  endforeach()
  # bench/hostile.sh's forger and measuring driver.
  add_executable(hostile_forge ${PROJECT_SOURCE_DIR}/bench/hostile_forge.cpp)
  target_link_libraries(hostile_forge PRIVATE amrg ZLIB::ZLIB amrg_warnings)
endif()

# ---------------------------------------------------------------------------
# Fuzzing (docs: fuzz/README.md). Every fuzz/fuzz_<target>.cpp defines
# LLVMFuzzerTestOneInput.
#  - Always (with the tests): replay_<target>, the target plus
#    fuzz/replay_main.cpp, built by any compiler and registered as the ctest
#    test replay_<target> over fuzz/corpus/<target>/, so the corpus runs in the
#    normal and the sanitizer test pass.
#  - AMRG_BUILD_FUZZ=ON (clang): fuzz_<target>, linked with libFuzzer; the
#    library is then instrumented for coverage, ASan and UBSan.
# ---------------------------------------------------------------------------
option(AMRG_BUILD_FUZZ "Build the libFuzzer targets fuzz_<target> (clang only)" OFF)
file(GLOB AMRG_FUZZ_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/fuzz_*.cpp)
if(AMRG_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "AMRG_BUILD_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(AMRG_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_compile_options(amrg PRIVATE -fsanitize=fuzzer-no-link ${AMRG_FUZZ_FLAGS})
  target_link_options(amrg INTERFACE ${AMRG_FUZZ_FLAGS})  # whatever links the instrumented library
endif()
foreach(src ${AMRG_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "^fuzz_" "" target ${name})
  if(AMRG_BUILD_TESTS)
    add_executable(replay_${target} ${src} ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
    target_link_libraries(replay_${target} PRIVATE amrg ZLIB::ZLIB amrg_warnings)
    target_include_directories(replay_${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)  # internal stage headers
    if(AMRG_BUILD_FUZZ)
      target_compile_options(replay_${target} PRIVATE ${AMRG_FUZZ_FLAGS})
      target_link_options(replay_${target} PRIVATE ${AMRG_FUZZ_FLAGS})
    endif()
    add_test(NAME replay_${target}
             COMMAND replay_${target} ${PROJECT_SOURCE_DIR}/fuzz/corpus/${target})
    set_tests_properties(replay_${target} PROPERTIES TIMEOUT 600)
  endif()
  if(AMRG_BUILD_FUZZ)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE amrg ZLIB::ZLIB amrg_warnings)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${AMRG_FUZZ_FLAGS})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer ${AMRG_FUZZ_FLAGS})
  endif()
endforeach()
