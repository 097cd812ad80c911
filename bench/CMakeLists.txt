# Google Benchmark programs; each measures its own baseline in the same binary.
# apb_add_bench(name [CONTEXT_MAIN] SOURCES ... LIBS ...); CONTEXT_MAIN: bench_main.cc's
# main, which names the CPU and the GEMM kernel in the output
function(apb_add_bench name)
  cmake_parse_arguments(B "CONTEXT_MAIN" "" "SOURCES;LIBS" ${ARGN})
  if(B_CONTEXT_MAIN)
    list(APPEND B_SOURCES ${PROJECT_SOURCE_DIR}/bench/bench_main.cc)
    list(APPEND B_LIBS apb_nn)
  endif()
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark)
endfunction()

file(GLOB APB_BENCH_CMAKE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${APB_BENCH_CMAKE})
  include(${f})
endforeach()
