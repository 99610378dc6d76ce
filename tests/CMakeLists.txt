find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(common)  # what the tests share: first, the others link it
add_subdirectory(can)
add_subdirectory(sim)
add_subdirectory(control)
add_subdirectory(commission)
add_subdirectory(bus)
add_subdirectory(safety)
add_subdirectory(daemon)
add_subdirectory(bench)
add_subdirectory(vm)
add_subdirectory(serve)
add_subdirectory(integration)
add_subdirectory(hmi)
add_subdirectory(ipc)

# Fuzz targets (clang libFuzzer with ASan + UBSan, tests/fuzz/): off by default; scripts/fuzz
# configures build-fuzz/ with clang and -DBOOMDAMP_FUZZ=ON and builds only them.
option(BOOMDAMP_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)
if(BOOMDAMP_FUZZ)
  add_subdirectory(fuzz)
endif()
# In every build: the committed fuzz seeds and dictionaries match the repository's inputs (a new
# scenario, a new plant key), without clang.
add_test(NAME fuzz.seeds_current
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/make_seeds.py --check)
set_tests_properties(fuzz.seeds_current PROPERTIES LABELS sim)
add_subdirectory(faults)
