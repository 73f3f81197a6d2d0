#include "formats/archive/dtype.h"

#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>

namespace sokudo {

size_t dtype_size(DType t) {
  switch (t) {
    case DType::kU8:
    case DType::kI8:
      return 1;
    case DType::kU16:
    case DType::kI16:
    case DType::kF16:
      return 2;
    case DType::kU32:
    case DType::kI32:
    case DType::kF32:
      return 4;
    case DType::kU64:
    case DType::kI64:
    case DType::kF64:
      return 8;
  }
  assert(false);
  return 0;
}

bool dtype_is_float(DType t) { return t == DType::kF16 || t == DType::kF32 || t == DType::kF64; }

bool dtype_is_signed(DType t) {
  return t == DType::kI8 || t == DType::kI16 || t == DType::kI32 || t == DType::kI64 || dtype_is_float(t);
}

bool dtype_valid(uint8_t raw) { return raw >= 1 && raw <= 11; }

const char* dtype_name(DType t) {
  switch (t) {
    case DType::kU8:
      return "u8";
    case DType::kI8:
      return "i8";
    case DType::kU16:
      return "u16";
    case DType::kI16:
      return "i16";
    case DType::kU32:
      return "u32";
    case DType::kI32:
      return "i32";
    case DType::kU64:
      return "u64";
    case DType::kI64:
      return "i64";
    case DType::kF16:
      return "f16";
    case DType::kF32:
      return "f32";
    case DType::kF64:
      return "f64";
  }
  return "?";
}

std::optional<DType> dtype_from_name(std::string_view s) {
  for (uint8_t i = 1; i <= 11; ++i) {
    if (s == dtype_name(DType(i))) return DType(i);
  }
  return std::nullopt;
}

double dtype_lowest(DType t) {
  switch (t) {
    case DType::kU8:
    case DType::kU16:
    case DType::kU32:
    case DType::kU64:
      return 0;
    case DType::kI8:
      return -128;
    case DType::kI16:
      return -32768;
    case DType::kI32:
      return -2147483648.0;
    case DType::kI64:
      return -9223372036854775808.0;
    case DType::kF16:
      return -65504.0;
    case DType::kF32:
      return -double(std::numeric_limits<float>::max());
    case DType::kF64:
      return -std::numeric_limits<double>::max();
  }
  return 0;
}

double dtype_highest(DType t) {
  switch (t) {
    case DType::kU8:
      return 255;
    case DType::kI8:
      return 127;
    case DType::kU16:
      return 65535;
    case DType::kI16:
      return 32767;
    case DType::kU32:
      return 4294967295.0;
    case DType::kI32:
      return 2147483647.0;
    case DType::kU64:
      return 18446744073709551615.0;
    case DType::kI64:
      return 9223372036854775807.0;
    case DType::kF16:
      return 65504.0;
    case DType::kF32:
      return double(std::numeric_limits<float>::max());
    case DType::kF64:
      return std::numeric_limits<double>::max();
  }
  return 0;
}

uint16_t float_to_half(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  const uint32_t sign = (x >> 16) & 0x8000u;
  const uint32_t exp = (x >> 23) & 0xffu;
  uint32_t mant = x & 0x7fffffu;
  if (exp == 0xff) {  // Inf or NaN (keep NaN quiet and non-zero)
    return uint16_t(sign | 0x7c00u | (mant ? 0x200u | (mant >> 13) : 0u));
  }
  const int e = int(exp) - 127 + 15;
  if (e >= 31) return uint16_t(sign | 0x7c00u);  // overflow -> Inf
  if (e <= 0) {                                  // subnormal half or zero
    if (e < -10) return uint16_t(sign);
    mant |= 0x800000u;         // implicit bit
    const int shift = 14 - e;  // 14..24
    uint32_t half_mant = mant >> shift;
    const uint32_t rem = mant & ((1u << shift) - 1u);
    const uint32_t halfway = 1u << (shift - 1);
    if (rem > halfway || (rem == halfway && (half_mant & 1u))) ++half_mant;
    return uint16_t(sign | half_mant);  // a carry into the exponent field is correct
  }
  uint32_t h = sign | (uint32_t(e) << 10) | (mant >> 13);
  const uint32_t rem = mant & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;  // carry may round up to Inf: correct
  return uint16_t(h);
}

float half_to_float(uint16_t h) {
  const uint32_t sign = uint32_t(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  uint32_t x;
  if (exp == 0) {
    if (mant == 0) {
      x = sign;
    } else {  // subnormal: value = mant * 2^-24
      float v = std::ldexp(float(mant), -24);
      std::memcpy(&x, &v, 4);
      x |= sign;
    }
  } else if (exp == 31) {
    x = sign | 0x7f800000u | (mant << 13);
  } else {
    x = sign | ((exp - 15 + 127) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &x, 4);
  return f;
}

template <typename T>
static T load(const void* data, size_t i) {
  T v;
  std::memcpy(&v, static_cast<const unsigned char*>(data) + i * sizeof(T), sizeof(T));
  return v;
}

template <typename T>
static void put(void* data, size_t i, T v) {
  std::memcpy(static_cast<unsigned char*>(data) + i * sizeof(T), &v, sizeof(T));
}

double load_as_double(DType t, const void* data, size_t i) {
  switch (t) {
    case DType::kU8:
      return load<uint8_t>(data, i);
    case DType::kI8:
      return load<int8_t>(data, i);
    case DType::kU16:
      return load<uint16_t>(data, i);
    case DType::kI16:
      return load<int16_t>(data, i);
    case DType::kU32:
      return load<uint32_t>(data, i);
    case DType::kI32:
      return load<int32_t>(data, i);
    case DType::kU64:
      return double(load<uint64_t>(data, i));
    case DType::kI64:
      return double(load<int64_t>(data, i));
    case DType::kF16:
      return half_to_float(load<uint16_t>(data, i));
    case DType::kF32:
      return load<float>(data, i);
    case DType::kF64:
      return load<double>(data, i);
  }
  return 0;
}

template <typename T>
static T saturate_round(double v) {
  if (std::isnan(v)) return T(0);
  v = std::nearbyint(v);  // default rounding mode: half to even
  const double lo = double(std::numeric_limits<T>::lowest());
  const double hi = double(std::numeric_limits<T>::max());
  if (v <= lo) return std::numeric_limits<T>::lowest();
  if (v >= hi) return std::numeric_limits<T>::max();
  return T(v);
}

void store_from_double(DType t, void* data, size_t i, double v) {
  switch (t) {
    case DType::kU8:
      put(data, i, saturate_round<uint8_t>(v));
      break;
    case DType::kI8:
      put(data, i, saturate_round<int8_t>(v));
      break;
    case DType::kU16:
      put(data, i, saturate_round<uint16_t>(v));
      break;
    case DType::kI16:
      put(data, i, saturate_round<int16_t>(v));
      break;
    case DType::kU32:
      put(data, i, saturate_round<uint32_t>(v));
      break;
    case DType::kI32:
      put(data, i, saturate_round<int32_t>(v));
      break;
    case DType::kU64:
      put(data, i, saturate_round<uint64_t>(v));
      break;
    case DType::kI64:
      put(data, i, saturate_round<int64_t>(v));
      break;
    case DType::kF16:
      put(data, i, float_to_half(float(v)));
      break;
    case DType::kF32:
      put(data, i, float(v));
      break;
    case DType::kF64:
      put(data, i, v);
      break;
  }
}

void byteswap_inplace(void* data, size_t n, size_t elem_size) {
  auto* p = static_cast<unsigned char*>(data);
  switch (elem_size) {
    case 1:
      return;
    case 2:
      for (size_t i = 0; i < n; ++i) {
        uint16_t v;
        std::memcpy(&v, p + 2 * i, 2);
        v = __builtin_bswap16(v);
        std::memcpy(p + 2 * i, &v, 2);
      }
      return;
    case 4:
      for (size_t i = 0; i < n; ++i) {
        uint32_t v;
        std::memcpy(&v, p + 4 * i, 4);
        v = __builtin_bswap32(v);
        std::memcpy(p + 4 * i, &v, 4);
      }
      return;
    case 8:
      for (size_t i = 0; i < n; ++i) {
        uint64_t v;
        std::memcpy(&v, p + 8 * i, 8);
        v = __builtin_bswap64(v);
        std::memcpy(p + 8 * i, &v, 8);
      }
      return;
    default:
      assert(false);
  }
}

}  // namespace sokudo
