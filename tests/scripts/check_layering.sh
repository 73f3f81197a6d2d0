#!/bin/sh
# formats/ and tools/ must build on machines without a GPU stack: no Vulkan or GLFW includes.
root=$1
hits=$(grep -rlE '#include *[<"](vulkan/|GLFW/|glslang/)' "$root/formats" "$root/tools" 2>/dev/null)
if [ -n "$hits" ]; then
  echo "formats/ or tools/ include Vulkan/GLFW/glslang headers:"; echo "$hits"; exit 1
fi
echo "layering ok"
