# Warnings and sanitizers as INTERFACE targets, linked PRIVATE by every sokudo target.
add_library(sokudo_warnings INTERFACE)
target_compile_options(sokudo_warnings INTERFACE -Wall -Wextra -Wshadow -Wno-missing-field-initializers)
if(SOKUDO_WERROR)
  target_compile_options(sokudo_warnings INTERFACE -Werror)
endif()

add_library(sokudo_sanitize INTERFACE)
if(SOKUDO_SANITIZE)
  target_compile_options(sokudo_sanitize INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                   -fno-sanitize-recover=undefined)
  target_link_options(sokudo_sanitize INTERFACE -fsanitize=address,undefined)
endif()
