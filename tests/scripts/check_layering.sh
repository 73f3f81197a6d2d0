#!/bin/sh
# The layers and what each may include (docs/architecture.md, "Layers and targets"):
#   formats/archive/  nothing of the project above it (no formats/io/, tools/, player/), no GPU stack
#   formats/io/       formats/archive/ only (no tools/, player/), no GPU stack
#   tools/            formats/ only; no player/, no GPU stack (it builds on machines without Vulkan)
#   player/           formats/archive/ only; no formats/io/, no tools/
# Run by the build (target sokudo_layering, part of ALL) and by ctest; exits 1 naming each
# offending include.
root=$1
bad=0
check() {  # DIR PATTERN WHAT
  hits=$(grep -rnE "#include *[<\"]($2)" "$root/$1" 2>/dev/null)
  if [ -n "$hits" ]; then
    echo "layering: $1/ must not include $3:"; echo "$hits"; bad=1
  fi
}
check formats/archive 'formats/io/' 'formats/io/ (the archive stands below the file formats)'
check formats 'tools/|player/' 'tools/ or player/'
check formats 'vulkan/|GLFW/|glslang/' 'Vulkan, GLFW or glslang headers'
check tools 'player/' 'player/'
check tools 'vulkan/|GLFW/|glslang/' 'Vulkan, GLFW or glslang headers'
check player 'tools/|formats/io/' 'tools/ or formats/io/ (the player links sokudo_archive alone)'
[ $bad = 0 ] && echo "layering ok"
exit $bad
