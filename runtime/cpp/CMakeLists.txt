# The C++ runtime of revtool's JSON export: a header-only library, a command-line program and
# its CTest suite. docs/runtime.md.
#   cmake -S runtime/cpp -B build/cpp -DCMAKE_BUILD_TYPE=Release && cmake --build build/cpp && ctest --test-dir build/cpp
cmake_minimum_required(VERSION 3.14)
project(revtool_runtime LANGUAGES CXX)

find_package(nlohmann_json 3.2 REQUIRED)

add_library(revtool_runtime INTERFACE)
target_include_directories(revtool_runtime INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(revtool_runtime INTERFACE cxx_std_17)
target_link_libraries(revtool_runtime INTERFACE nlohmann_json::nlohmann_json)
# Decision-identical to the numpy runtime: no contraction into FMA, no fast-math.
target_compile_options(revtool_runtime INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-ffp-contract=off -fno-fast-math>)

add_executable(revtool_assess tools/revtool_assess.cpp)
target_link_libraries(revtool_assess PRIVATE revtool_runtime)
target_compile_options(revtool_assess PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra>)

include(CTest)
if(BUILD_TESTING)
  add_executable(revtool_runtime_tests tests/test_runtime.cpp)
  target_link_libraries(revtool_runtime_tests PRIVATE revtool_runtime)
  target_compile_options(revtool_runtime_tests PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra>)
  add_test(NAME runtime_unit_tests COMMAND revtool_runtime_tests ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  add_test(NAME assess_cli_usage COMMAND revtool_assess)
  set_tests_properties(assess_cli_usage PROPERTIES WILL_FAIL TRUE)
endif()
