// SHA-256 of files and bytes (OpenSSL's libcrypto), as lowercase hex: the
// fingerprints an export record keeps of every input it was checked with.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace traverse {

std::string sha256_hex(std::string_view bytes);
// nullopt (and `error` set to a sentence) when the file cannot be read.
std::optional<std::string> sha256_file(const std::string& path, std::string* error = nullptr);

}  // namespace traverse
