# libFuzzer targets (clang only): configure with the "fuzz" preset; scripts/fuzz.sh runs them.
foreach(target scenario checkpoint lammps_data vtu specimen calibration)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE grainlab_lib)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
