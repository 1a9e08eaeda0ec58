# hyvol._cuda: the CUDA ray marcher. The kernels build into a static library with nvcc;
# the nanobind module is host C++ only, so nanobind's compiler flags never reach nvcc.
if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
  # Turing to Hopper as machine code, plus Hopper PTX for later cards to JIT.
  set(CMAKE_CUDA_ARCHITECTURES 75-real 80-real 86-real 89-real 90)
endif()
enable_language(CUDA)
find_package(CUDAToolkit REQUIRED)
set(CMAKE_CUDA_STANDARD 17)
set(CMAKE_CUDA_STANDARD_REQUIRED ON)

file(GLOB HYVOL_CUDA_KERNELS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cu)
add_library(hyvol_cuda_engine STATIC ${HYVOL_CUDA_KERNELS})
target_include_directories(hyvol_cuda_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(hyvol_cuda_engine PROPERTIES POSITION_INDEPENDENT_CODE ON CUDA_RUNTIME_LIBRARY Static)
# No FMA contraction: the lattice t_k, the ray set-up and the sample positions must round
# as the Warp CPU kernels round them, or a ray's last sample can come and go between backends.
target_compile_options(hyvol_cuda_engine PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-O3 -lineinfo -fmad=false>)
# cudart is linked statically: the wheel then needs only the NVIDIA driver at run time.
target_link_libraries(hyvol_cuda_engine PUBLIC CUDA::cudart_static)

nanobind_add_module(_cuda NB_STATIC ${CMAKE_CURRENT_SOURCE_DIR}/bindings.cpp)
target_link_libraries(_cuda PRIVATE hyvol_cuda_engine)
install(TARGETS _cuda LIBRARY DESTINATION hyvol)
