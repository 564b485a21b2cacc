# kr6gen.cmake: the C kernels kr6gen generated, as CMake library targets.
#
# Copy this file into your firmware project (or include it from a kr6gen
# checkout) and point it at the folder `kr6gen generate --out` wrote:
#
#   set(KR6GEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/generated)  # holds f64/ f32/ fixed/
#   set(KR6GEN_PREFIX kr6)                                  # the model's [robot] prefix
#   include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/kr6gen.cmake)
#   target_link_libraries(firmware PRIVATE kr6gen::f32)
#
# and include the headers by their variant folder: #include "f32/kr6.h",
# #include "fixed/kr6.h" (every variant's header is <prefix>.h).
#
# Targets, one static library per variant folder present (built when something
# links it):
#   kr6gen::f64    <prefix>_ kernels in IEEE double, ISO C90, <math.h>; links libm
#   kr6gen::f32    <prefix>_ kernels in IEEE float, ISO C99, <math.h>; links libm
#   kr6gen::fixed  <prefix>x_ kernels in 32-bit fixed point, ISO C99, <stdint.h> and <stddef.h> only
# f64 and f32 define the same <prefix>_ names: link one of them (either links
# beside fixed).
#
# Each target compiles in the ISO mode of its standard (no GNU extensions: gcc
# contracts a*b + c into fused multiply-adds in its GNU modes) and, with gcc or
# clang, with -ffp-contract=off: the headers' error bounds assume every
# operation rounded on its own. With KR6GEN_STRICT ON they also compile with the
# warnings kr6gen's own tests use, as errors. Other compilers: give them the
# equivalent of -ffp-contract=off and no fast floating-point mode (README,
# "Integrating generated/ into firmware").

if(NOT DEFINED KR6GEN_DIR)
  message(FATAL_ERROR "kr6gen.cmake: set KR6GEN_DIR to the folder kr6gen generated "
                      "(the one holding f64/, f32/ and fixed/) before include()")
endif()
if(NOT DEFINED KR6GEN_PREFIX)
  set(KR6GEN_PREFIX kr6)
endif()
option(KR6GEN_STRICT "compile the kernels with -Wall -Wextra -Wpedantic -Wconversion -Werror" OFF)

function(_kr6gen_variant variant standard uses_libm)
  set(dir "${KR6GEN_DIR}/${variant}")
  if(NOT EXISTS "${dir}/${KR6GEN_PREFIX}.c" OR TARGET kr6gen_${variant})
    return()
  endif()
  add_library(kr6gen_${variant} STATIC EXCLUDE_FROM_ALL "${dir}/${KR6GEN_PREFIX}.c")
  add_library(kr6gen::${variant} ALIAS kr6gen_${variant})
  # include "f32/<prefix>.h", "fixed/<prefix>.h": the variants' headers share a name, and
  # a variant folder on the include path would let a header named after a
  # standard one (a prefix "math") shadow it
  target_include_directories(kr6gen_${variant} PUBLIC "${KR6GEN_DIR}")
  set_target_properties(kr6gen_${variant} PROPERTIES
    C_STANDARD ${standard} C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(kr6gen_${variant} PRIVATE -ffp-contract=off)
    if(KR6GEN_STRICT)
      target_compile_options(kr6gen_${variant} PRIVATE
        -Wall -Wextra -Wpedantic -Wconversion -Werror)
      if(NOT variant STREQUAL "f64")
        target_compile_options(kr6gen_${variant} PRIVATE -Wdouble-promotion -Wfloat-conversion)
      endif()
    endif()
  endif()
  if(uses_libm AND NOT MSVC)
    target_link_libraries(kr6gen_${variant} PUBLIC m)
  endif()
endfunction()

_kr6gen_variant(f64 90 TRUE)
_kr6gen_variant(f32 99 TRUE)
_kr6gen_variant(fixed 99 FALSE)

if(NOT TARGET kr6gen_f64 AND NOT TARGET kr6gen_f32 AND NOT TARGET kr6gen_fixed)
  message(FATAL_ERROR "kr6gen.cmake: no ${KR6GEN_PREFIX}.c in ${KR6GEN_DIR}/f64, f32 or "
                      "fixed: run kr6gen generate, or set KR6GEN_PREFIX to the model's prefix")
endif()
