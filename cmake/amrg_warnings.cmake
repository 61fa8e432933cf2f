# One INTERFACE target carrying the warning flags; every target links it.
add_library(amrg_warnings INTERFACE)
target_compile_options(amrg_warnings INTERFACE -Wall -Wextra -Wshadow -Wno-unknown-pragmas)
if(AMRG_WERROR)
  target_compile_options(amrg_warnings INTERFACE -Werror)
endif()
