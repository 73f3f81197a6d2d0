// Element types of input files and stored bricks, and conversions between them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace sokudo {

// Values are written to archives: never renumber.
enum class DType : uint8_t {
  kU8 = 1,
  kI8 = 2,
  kU16 = 3,
  kI16 = 4,
  kU32 = 5,
  kI32 = 6,
  kU64 = 7,
  kI64 = 8,
  kF16 = 9,
  kF32 = 10,
  kF64 = 11,
};

size_t dtype_size(DType t);
bool dtype_is_float(DType t);
bool dtype_is_signed(DType t);
bool dtype_valid(uint8_t raw);
const char* dtype_name(DType t);                           // "u8", "i16", "f32", ...
std::optional<DType> dtype_from_name(std::string_view s);  // inverse of dtype_name
// Smallest and largest finite value representable (as double; u64/i64 rounded outward).
double dtype_lowest(DType t);
double dtype_highest(DType t);

// IEEE binary16 conversions, round to nearest even, with correct subnormals, Inf and NaN.
uint16_t float_to_half(float f);
float half_to_float(uint16_t h);

// Reads element i of a buffer of type t as double (f16 decoded).
double load_as_double(DType t, const void* data, size_t i);
// Stores v into element i, rounding half to even and saturating to the type's range; NaN stores 0
// for integer types.
void store_from_double(DType t, void* data, size_t i, double v);

// Reverses the byte order of n elements of size elem_size in place.
void byteswap_inplace(void* data, size_t n, size_t elem_size);

}  // namespace sokudo
