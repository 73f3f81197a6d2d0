/* Compiled into every target of a SOKUDO_SANITIZE / SOKUDO_FUZZ build (cmake/sokudo_warnings.cmake).
 * A sanitizer finding (ASan error, LeakSanitizer leak, UBSan report) exits 86, a code no sokudo
 * program uses (0-5, sokudo-play 0-4), so a test that expects a documented exit code fails on a
 * finding in a refusal path instead of mistaking it for the refusal. Environment options
 * (ASAN_OPTIONS, UBSAN_OPTIONS, LSAN_OPTIONS) still add to or override these. */
const char* __asan_default_options(void);
const char* __ubsan_default_options(void);
const char* __lsan_default_options(void);

const char* __asan_default_options(void) { return "exitcode=86:halt_on_error=1:detect_leaks=1"; }
const char* __ubsan_default_options(void) { return "exitcode=86:halt_on_error=1:print_stacktrace=1"; }
const char* __lsan_default_options(void) { return "exitcode=86"; }
