# ul_defaults(target): the project's language level and warnings, applied to every target.
function(ul_defaults tgt)
  target_compile_features(${tgt} PUBLIC cxx_std_20)
  set_target_properties(${tgt} PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
  # -Wno-restrict: GCC 12 false positive on `"literal" + std::string` (GCC PR 105329).
  target_compile_options(${tgt} PRIVATE -Wall -Wextra)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${tgt} PRIVATE -Wno-restrict)
  endif()
  if(UL_WERROR)
    target_compile_options(${tgt} PRIVATE -Werror)
  endif()
  if(UL_ASSERTIONS)
    target_compile_options(${tgt} PRIVATE -UNDEBUG)
  endif()
endfunction()

# ul_glob_sources(out_var dir): every .cc under dir, re-globbed when files are added.
function(ul_glob_sources out dir)
  file(GLOB_RECURSE found CONFIGURE_DEPENDS ${dir}/*.cc)
  list(FILTER found EXCLUDE REGEX "_test\\.cc$|_bench\\.cc$")
  set(${out} ${found} PARENT_SCOPE)
endfunction()
