# libFuzzer targets (docs/RELIABILITY.md), built with -DISS8051_FUZZ=ON and clang:
#   cmake --preset sanitize   (build-asan: clang, also the unit tests and the firmware), or
#   cmake -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang \
#         -DISS8051_FUZZ=ON -DBUILD_TESTING=OFF -DISS8051_BUILD_FIRMWARE=OFF
# Every library is compiled with -fsanitize=fuzzer-no-link,address,undefined (set in the
# top-level CMakeLists.txt); the targets link libFuzzer's main. scripts/fuzz.sh runs them.
set(ISS8051_FUZZ_TARGETS fuzz_image fuzz_symbols fuzz_frames fuzz_budget fuzz_nsp_script fuzz_nsp_uart fuzz_cpu)
foreach(t ${ISS8051_FUZZ_TARGETS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE iss8051_ss411)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
