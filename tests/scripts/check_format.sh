#!/bin/sh
# Formatting (docs/style.md): every C/C++ source of formats/, tools/, player/ and tests/ (test
# data aside) as clang-format formats it with the repository's .clang-format. Exits 1 naming the
# files that differ; fix with: clang-format -i <files>. Run by ctest (formatting).
root=$1
cd "$root" || exit 2
command -v clang-format >/dev/null || { echo "check_format: clang-format not installed (scripts/setup installs it)"; exit 2; }
files=$(find formats tools player tests \( -path tests/data -prune \) -o \( -name '*.cpp' -o -name '*.h' -o -name '*.c' \) -print | sort)
bad=$(for f in $files; do clang-format --style=file "$f" | cmp -s - "$f" || echo "$f"; done)
if [ -n "$bad" ]; then
  echo "check_format: not formatted (clang-format -i):"; echo "$bad"; exit 1
fi
echo "formatting ok ($(echo "$files" | wc -w) files)"
