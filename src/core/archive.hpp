#pragma once
// Binary archives: the byte layer of grainlab's checkpoints (docs/checkpoints.md).
//
// One function per type describes its state for both directions:
//   template <class Ar> void archive(Ar& ar, Foo& x) { ar(x.a, x.b, x.list); }
// ByteWriter appends the fields, ByteReader reads them back in the same order. Records without
// owned memory (numbers, Eigen fixed-size vectors and matrices, plain structs of them) go as raw
// little-endian bytes; a vector of them as its count, its element size and one block, so a reader
// refuses a file written with another record layout instead of misreading it. A vector of other
// records, a string, or a type with its own archive() (found by argument-dependent lookup) goes
// field by field.
//
// A bool goes as one byte and a reader refuses any other value than 0 and 1; a record holding a
// bool has its own archive() for that reason.
//
// ByteReader never reads past its end and never allocates more than the bytes that remain could
// fill: a truncated or corrupted archive raises ArchiveError, never a crash or a huge allocation.
#include <bit>
#include <cstdint>
#include <cstring>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace grainlab {

static_assert(std::endian::native == std::endian::little,
              "grainlab's checkpoints are little-endian; a big-endian host needs byte swapping in core/archive.hpp");

class ArchiveError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A record copied as its bytes: it owns no memory (no vector, string or pointer inside).
template <class T>
inline constexpr bool kRawRecord = std::is_trivially_destructible_v<T> && !std::is_pointer_v<T> &&
                                   !std::is_member_pointer_v<T> && !std::is_empty_v<T>;

// A type with its own archive(ar, value), found by argument-dependent lookup; it takes precedence
// over raw bytes (a record with a bool inside must not be read as bytes: not every byte is a bool).
template <class Ar, class T>
concept HasArchive = requires(Ar& ar, T& v) { archive(ar, v); };

template <class T>
struct IsVector : std::false_type {};
template <class T, class A>
struct IsVector<std::vector<T, A>> : std::true_type {};

class ByteWriter {
 public:
  static constexpr bool kLoading = false;
  struct CountOnly {};

  using Sink = std::function<void(const char*, std::size_t)>;

  ByteWriter() = default;
  // A writer that only counts the bytes it would write (to reserve them before the real pass).
  explicit ByteWriter(CountOnly) : counting_(true) {}
  // A writer that hands its bytes to `sink` in pieces of about `chunk` bytes (a large state
  // streamed to a file without a copy of it in memory); flush() hands over the rest.
  ByteWriter(Sink sink, std::size_t chunk) : sink_(std::move(sink)), chunk_(chunk) { out_.reserve(chunk); }
  void flush() {
    if (sink_ && !out_.empty()) sink_(out_.data(), out_.size());
    streamed_ += out_.size();
    out_.clear();
  }

  template <class... T>
  void operator()(T&... v) {
    (put(v), ...);
  }
  const std::string& bytes() const { return out_; }
  std::string take() { return std::move(out_); }
  std::size_t size() const { return counting_ ? count_ : streamed_ + out_.size(); }
  void reserve(std::size_t n) {
    if (!sink_) out_.reserve(n);
  }
  void raw(const void* p, std::size_t n) {
    if (counting_) {
      count_ += n;
    } else if (sink_ && out_.size() + n > chunk_) {
      flush();
      if (n >= chunk_) {
        sink_(static_cast<const char*>(p), n);
        streamed_ += n;
      } else {
        out_.append(static_cast<const char*>(p), n);
      }
    } else {
      out_.append(static_cast<const char*>(p), n);
    }
  }

 private:
  template <class T>
  void put(T& v) {
    using U = std::remove_const_t<T>;
    if constexpr (std::is_empty_v<U>) {
      // nothing to store
    } else if constexpr (std::is_same_v<U, bool>) {
      const std::uint8_t b = v ? 1 : 0;
      raw(&b, 1);
    } else if constexpr (HasArchive<ByteWriter, U>) {
      archive(*this, const_cast<U&>(v));
    } else if constexpr (IsVector<U>::value) {
      using E = typename U::value_type;
      const std::uint64_t n = v.size();
      raw(&n, sizeof n);
      if constexpr (kRawRecord<E> && !HasArchive<ByteWriter, E> && !std::is_same_v<E, bool>) {
        const std::uint32_t size = sizeof(E);
        raw(&size, sizeof size);
        if (n) raw(v.data(), n * sizeof(E));
      } else {
        for (auto& e : v) put(e);
      }
    } else if constexpr (std::is_same_v<U, std::string>) {
      const std::uint64_t n = v.size();
      raw(&n, sizeof n);
      raw(v.data(), n);
    } else {
      static_assert(kRawRecord<U>, "a type that owns memory needs an archive() function");
      raw(&v, sizeof(U));
    }
  }

  std::string out_;
  bool counting_ = false;
  std::size_t count_ = 0;
  Sink sink_;
  std::size_t chunk_ = 0, streamed_ = 0;
};

class ByteReader {
 public:
  static constexpr bool kLoading = true;

  // `what` names the archive in messages (the file and section).
  ByteReader(const char* data, std::size_t size, std::string what) : p_(data), end_(data + size), what_(std::move(what)) {}

  template <class... T>
  void operator()(T&... v) {
    (get(v), ...);
  }
  std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
  void raw(void* dst, std::size_t n) {
    if (n > remaining()) fail("ends early");
    std::memcpy(dst, p_, n);
    p_ += n;
  }
  void skip(std::size_t n) {
    if (n > remaining()) fail("ends early");
    p_ += n;
  }
  [[noreturn]] void fail(const std::string& why) const { throw ArchiveError(what_ + ": " + why); }
  const std::string& what() const { return what_; }

 private:
  std::uint64_t count(std::size_t min_bytes_each) {
    std::uint64_t n = 0;
    raw(&n, sizeof n);
    if (min_bytes_each && n > remaining() / min_bytes_each) fail("a record count exceeds the bytes that follow");
    return n;
  }
  template <class T>
  void get(T& v) {
    if constexpr (std::is_empty_v<T>) {
      // nothing stored
    } else if constexpr (std::is_same_v<T, bool>) {
      std::uint8_t b = 0;
      raw(&b, 1);
      if (b > 1) fail("a flag that is neither 0 nor 1");
      v = b != 0;
    } else if constexpr (HasArchive<ByteReader, T>) {
      archive(*this, v);
    } else if constexpr (IsVector<T>::value) {
      using E = typename T::value_type;
      if constexpr (kRawRecord<E> && !HasArchive<ByteReader, E> && !std::is_same_v<E, bool>) {
        std::uint64_t n = 0;
        raw(&n, sizeof n);
        std::uint32_t size = 0;
        raw(&size, sizeof size);
        if (size != sizeof(E))
          fail("a record of " + std::to_string(size) + " bytes where this grainlab has " + std::to_string(sizeof(E)) +
               " (written by an incompatible build)");
        if (n > remaining() / sizeof(E)) fail("a record count exceeds the bytes that follow");
        v.resize(n);
        if (n) raw(v.data(), n * sizeof(E));
      } else {
        // Empty records take no bytes: their count is bounded by 2^30 instead (a vector of them
        // still holds a byte each).
        const std::uint64_t n = count(std::is_empty_v<E> ? 0 : 1);
        if (std::is_empty_v<E> && n > (std::uint64_t{1} << 30)) fail("a count of empty records above 2^30");
        v.clear();
        v.resize(n);
        for (auto& e : v) get(e);
      }
    } else if constexpr (std::is_same_v<T, std::string>) {
      const std::uint64_t n = count(1);
      v.resize(n);
      raw(v.data(), n);
    } else {
      static_assert(kRawRecord<T>, "a type that owns memory needs an archive() function");
      raw(&v, sizeof(T));
    }
  }

  const char* p_;
  const char* end_;
  std::string what_;
};

}  // namespace grainlab
