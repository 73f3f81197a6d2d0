#include "formats/archive/checksum.h"

#define XXH_STATIC_LINKING_ONLY  // XXH3_state_t by value
#include <xxhash.h>

namespace sokudo {
uint64_t checksum64(const void* data, size_t size) { return XXH3_64bits(data, size); }

struct Checksum64Stream::State {
  XXH3_state_t st;
};
Checksum64Stream::Checksum64Stream() : s_(std::make_unique<State>()) { XXH3_64bits_reset(&s_->st); }
Checksum64Stream::~Checksum64Stream() = default;
void Checksum64Stream::add(const void* data, size_t size) { XXH3_64bits_update(&s_->st, data, size); }
uint64_t Checksum64Stream::value() const { return XXH3_64bits_digest(&s_->st); }
}  // namespace sokudo
