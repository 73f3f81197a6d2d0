# Shaders (built into SPIR-V by CMake)
