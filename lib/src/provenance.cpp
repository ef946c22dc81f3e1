#include "aptk/core/provenance.h"

#include <xxhash.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <vector>

#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/version.h"

namespace aptk {

Xxh64::Xxh64() : state_(XXH64_createState()) { XXH64_reset(static_cast<XXH64_state_t*>(state_), 0); }
Xxh64::~Xxh64() { XXH64_freeState(static_cast<XXH64_state_t*>(state_)); }

void Xxh64::update(const void* data, std::size_t bytes) {
  XXH64_update(static_cast<XXH64_state_t*>(state_), data, bytes);
}

std::string Xxh64::hex() const {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx",
                static_cast<unsigned long long>(XXH64_digest(static_cast<const XXH64_state_t*>(state_))));
  return hex;
}

std::string file_xxh64(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(detail::concat("cannot read '", path, "' to hash it"));
  Xxh64 h;
  std::vector<char> buf(std::size_t(1) << 20);
  while (f) {
    f.read(buf.data(), std::streamsize(buf.size()));
    if (f.gcount() > 0) h.update(buf.data(), std::size_t(f.gcount()));
  }
  return h.hex();
}

std::string utc_timestamp() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

Provenance make_provenance(std::string command, const std::vector<std::string>& inputs) {
  Provenance p;
  p.tool_version = APTK_VERSION_STRING;
  p.command = std::move(command);
  p.created_utc = utc_timestamp();
  p.inputs = inputs;
  for (const auto& in : inputs) p.input_hashes.push_back(file_xxh64(in));
  return p;
}

void write_provenance(h5::File& file, std::string_view object, const Provenance& p) {
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ";") + x;
    return s;
  };
  file.set_attribute(object, "aptk_version", p.tool_version);
  file.set_attribute(object, "command", p.command);
  file.set_attribute(object, "created_utc", p.created_utc);
  if (!p.inputs.empty()) {
    file.set_attribute(object, "inputs", join(p.inputs));
    file.set_attribute(object, "input_xxh64", join(p.input_hashes));
  }
}

}  // namespace aptk
