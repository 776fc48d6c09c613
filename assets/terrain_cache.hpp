// The binary cache of a mesh terrain's triangles: opening a 35 MB,
// 1M-triangle OBJ costs assimp's text parse (seconds); every later open of
// the same content reads the merged triangles back (tens of milliseconds).
//
// Keyed by the file's content (a 64-bit hash of every byte and the byte
// count), the cache format version and the reader's options, so an edited
// file, a new reader or other options miss and write a new entry. The cache
// is untrusted input: a header with its own checksum, counts checked against
// the file size and the memory limit, a checksum over the payload, indices
// and coordinates checked again; anything wrong is a miss and is rewritten.
// A cache that cannot be read or written never makes a load fail.
//
// The hash is not cryptographic: it keys a cache of files the user already
// trusts (a deliberately forged collision would only give a wrong terrain
// from a file the attacker could have edited anyway).
#pragma once

#include "assets/terrain_io.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace traverse {

// 64-bit hash of bytes (4 lanes of multiply-xorshift over 8-byte words,
// a final avalanche), chained through `seed`.
uint64_t hash_bytes(const void* data, size_t size, uint64_t seed = 0);

struct TerrainCacheKey {
    uint64_t content_hash = 0;   // hash_bytes of the whole source file
    uint64_t content_bytes = 0;  // its size
    uint64_t options = 0;        // the reader's version and options
    bool operator==(const TerrainCacheKey&) const = default;
};

// Hashes the file (reads it once). nullopt when it cannot be read.
std::optional<TerrainCacheKey> terrain_cache_key(const std::string& source_path, uint64_t options);

// The directory the cache lives in (created), or "" for no cache: disabled,
// TRAVERSE_CACHE=off, or no writable place ($XDG_CACHE_HOME/traverse, else
// ~/.cache/traverse, unless options.directory names one).
std::string terrain_cache_directory(const TerrainCacheOptions& options);
// The entry's file in `directory`.
std::string terrain_cache_file(const std::string& directory, const TerrainCacheKey& key);

struct CachedTerrain {
    TerrainMesh mesh;
    std::vector<std::string> warnings;  // the reader's warnings on the first open (messages)
};

// A cache file's bytes, checked against the key and the limit. With
// check_sums false the checksums are not compared (the fuzz target reaches
// the structure behind them); everything else is still checked.
std::optional<CachedTerrain> parse_terrain_cache(const uint8_t* data, size_t size, const TerrainCacheKey& key,
                                                 const TerrainLimits& limits, bool check_sums = true);
// Reads and parses a cache file; nullopt on any problem (missing, short,
// foreign, corrupt, another key, over the limit).
std::optional<CachedTerrain> read_terrain_cache(const std::string& cache_file, const TerrainCacheKey& key,
                                                const TerrainLimits& limits);
// The bytes of a cache file (write_terrain_cache writes these).
std::vector<uint8_t> terrain_cache_bytes(const TerrainCacheKey& key, const CachedTerrain& entry);
// Writes atomically (a temporary file renamed over the entry), then keeps the
// directory under its size budget (oldest entries removed). False on failure,
// which callers ignore.
bool write_terrain_cache(const std::string& cache_file, const TerrainCacheKey& key, const CachedTerrain& entry);

}  // namespace traverse
