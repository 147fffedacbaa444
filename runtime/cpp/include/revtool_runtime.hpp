// revtool_runtime.hpp — header-only C++17 runtime for revtool's JSON model export.
//
// Loads what `revtool export MODEL --format json` writes (schema: docs/export.md) and answers
// assess(state, action) / query(state, action) exactly as the numpy runtime (revtool/runtime.py)
// does: the same checks on load (format and version, the content SHA-256, the manifest's fields,
// the arrays' dtypes, shapes, bounds, d_rev recomputed) and the same arithmetic in the same order
// (distances summed channel by channel, or numpy's pairwise sum above 24 channels; weights
// 1/i^power by std::pow; numpy's pairwise sums for v_rev), so decisions are identical and values
// agree to the last bit on IEEE-754 hardware. Compile without -ffast-math and with
// -ffp-contract=off. Dependency: nlohmann/json (3.x) only. docs/runtime.md describes it.
//
//   revtool::ReversibilityModel m = revtool::ReversibilityModel::load("k.json");
//   revtool::Assessment a = m.assess(state, "F");   // a.irreversibility, a.prediction, a.undo
//
// The contact model (kind "contact", `revtool learn --assessor contact`) loads as
// revtool::ContactModel and answers the same assess(state, action) (revtool.runtime.RuntimeContactModel).
//
// Every failure to load is one revtool::ModelError naming the file and what is wrong.
#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace revtool {

inline constexpr const char* EXPORT_FORMAT = "revtool-export";
inline constexpr int EXPORT_VERSION = 2;
inline constexpr const char* MODEL_FORMAT = "revtool-model";
inline constexpr int MODEL_FORMAT_MAJOR = 1;
inline constexpr int MAX_JSON_DEPTH = 32;
inline constexpr std::uint64_t MAX_MANIFEST_BYTES = 16ull << 20;
inline constexpr std::uint64_t DEFAULT_MAX_ARRAY_BYTES = 4ull << 30;
inline constexpr int ROW_MAJOR_CHANNELS = 24;
inline constexpr double MAX_DISTANCE = 1e300;
inline constexpr double D_REV_RTOL = 1e-9;
inline constexpr double MIN_SCALE = 1e-6, MAX_SCALE = 1e6;
/// Reversibility model versions: 1 — one eps_orig/eps_rev; 2 — per-action predictors (thresholds.per_action).
inline constexpr int REVERSIBILITY_MODEL_VERSION = 2;
/// Contact model versions: 1 — first release (remembered contacts: near mask + values, params.near/tol).
inline constexpr int CONTACT_MODEL_VERSION = 1;
/// A contact model's verdict threshold (irreversibility 1.0 = contact predicted, 0.0 = not).
inline constexpr double CONTACT_THRESHOLD = 0.5;
/// A reversibility of rows (k, k+1) learned by observe() is usable from row k + 3 (revtool.runtime.AVAILABLE_LAG).
inline constexpr std::int64_t AVAILABLE_LAG = 3;

/// Any file the runtime cannot use, and any query it cannot answer (wrong width, NaN, unknown action).
class ModelError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

using json = nlohmann::json;

// ------------------------------------------------------------------------------ SHA-256 (FIPS 180-4)

class Sha256 {
public:
    Sha256() { reset(); }
    void reset() {
        static const std::uint32_t init[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                              0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
        std::memcpy(h_, init, sizeof h_);
        len_ = 0;
        fill_ = 0;
    }
    Sha256& update(const void* data, std::size_t n) {
        const auto* p = static_cast<const unsigned char*>(data);
        len_ += n;
        while (n > 0) {
            std::size_t take = std::min<std::size_t>(64 - fill_, n);
            std::memcpy(buf_ + fill_, p, take);
            fill_ += take;
            p += take;
            n -= take;
            if (fill_ == 64) {
                block(buf_);
                fill_ = 0;
            }
        }
        return *this;
    }
    Sha256& update(const std::string& s) { return update(s.data(), s.size()); }
    /// The digest as 64 lowercase hex digits (the object is reset afterwards).
    std::string hexdigest() {
        std::uint64_t bits = len_ * 8;
        unsigned char pad = 0x80;
        update(&pad, 1);
        unsigned char zero = 0;
        while (fill_ != 56) update(&zero, 1);
        unsigned char lenb[8];
        for (int i = 0; i < 8; ++i) lenb[i] = static_cast<unsigned char>(bits >> (56 - 8 * i));
        update(lenb, 8);
        static const char* hex = "0123456789abcdef";
        std::string out;
        for (std::uint32_t w : h_)
            for (int s = 28; s >= 0; s -= 4) out += hex[(w >> s) & 0xf];
        reset();
        return out;
    }

private:
    static std::uint32_t rotr(std::uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }
    void block(const unsigned char* p) {
        static const std::uint32_t k[64] = {
            0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
            0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
            0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
            0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
            0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
            0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
            0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
            0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};
        std::uint32_t w[64];
        for (int i = 0; i < 16; ++i)
            w[i] = (std::uint32_t(p[4 * i]) << 24) | (std::uint32_t(p[4 * i + 1]) << 16) |
                   (std::uint32_t(p[4 * i + 2]) << 8) | std::uint32_t(p[4 * i + 3]);
        for (int i = 16; i < 64; ++i) {
            std::uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
            std::uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16] + s0 + w[i - 7] + s1;
        }
        std::uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
        for (int i = 0; i < 64; ++i) {
            std::uint32_t t1 = h + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + k[i] + w[i];
            std::uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
            h = g; g = f; f = e; e = d + t1; d = c; c = b; b = a; a = t1 + t2;
        }
        h_[0] += a; h_[1] += b; h_[2] += c; h_[3] += d; h_[4] += e; h_[5] += f; h_[6] += g; h_[7] += h;
    }
    std::uint32_t h_[8];
    std::uint64_t len_;
    std::size_t fill_;
    unsigned char buf_[64];
};

inline std::string sha256_hex(const std::string& data) { return Sha256().update(data).hexdigest(); }

// ------------------------------------------------------------- canonical JSON (Python's json.dumps)

namespace detail {

/// Python's repr(float): the shortest digits that round-trip, fixed notation for decimal
/// exponents -4 < decpt <= 16, otherwise d.ddde+XX (two exponent digits at least).
inline std::string py_float_repr(double v) {
    if (!std::isfinite(v)) throw ModelError("a non-finite number in the manifest (JSON has none)");
    if (v == 0.0) return std::signbit(v) ? "-0.0" : "0.0";
    char buf[64];
    auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::scientific);
    std::string s(buf, res.ptr);
    std::string sign;
    if (s[0] == '-') {
        sign = "-";
        s.erase(0, 1);
    }
    std::size_t epos = s.find('e');
    std::string mant = s.substr(0, epos);
    int exp10 = std::atoi(s.c_str() + epos + 1);
    std::string digits;
    for (char c : mant)
        if (c != '.') digits += c;
    int nd = static_cast<int>(digits.size());
    int decpt = exp10 + 1;
    std::string out;
    if (decpt <= -4 || decpt > 16) {
        out = digits.substr(0, 1);
        if (nd > 1) out += "." + digits.substr(1);
        int e = decpt - 1;
        out += e < 0 ? "e-" : "e+";
        std::string es = std::to_string(e < 0 ? -e : e);
        if (es.size() < 2) es = "0" + es;
        out += es;
    } else if (decpt <= 0) {
        out = "0." + std::string(static_cast<std::size_t>(-decpt), '0') + digits;
    } else if (decpt >= nd) {
        out = digits + std::string(static_cast<std::size_t>(decpt - nd), '0') + ".0";
    } else {
        out = digits.substr(0, static_cast<std::size_t>(decpt)) + "." + digits.substr(static_cast<std::size_t>(decpt));
    }
    return sign + out;
}

inline void append_u16(std::string& out, unsigned cp) {
    static const char* hex = "0123456789abcdef";
    out += "\\u";
    for (int s = 12; s >= 0; s -= 4) out += hex[(cp >> s) & 0xf];
}

/// A string as Python's json.dumps writes it (ensure_ascii: everything outside ' '..'~' escaped).
inline void py_string(std::string& out, const std::string& s) {
    out += '"';
    for (std::size_t i = 0; i < s.size();) {
        auto c = static_cast<unsigned char>(s[i]);
        unsigned cp;
        std::size_t n;
        if (c < 0x80) { cp = c; n = 1; }
        else if ((c >> 5) == 0x6) { cp = c & 0x1f; n = 2; }
        else if ((c >> 4) == 0xe) { cp = c & 0x0f; n = 3; }
        else { cp = c & 0x07; n = 4; }
        if (i + n > s.size()) throw ModelError("a manifest string is not valid UTF-8");
        for (std::size_t k = 1; k < n; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + k]) & 0x3f);
        i += n;
        switch (cp) {
            case '"': out += "\\\""; continue;
            case '\\': out += "\\\\"; continue;
            case '\n': out += "\\n"; continue;
            case '\r': out += "\\r"; continue;
            case '\t': out += "\\t"; continue;
            case '\b': out += "\\b"; continue;
            case '\f': out += "\\f"; continue;
            default: break;
        }
        if (cp >= 0x20 && cp <= 0x7e) {
            out += static_cast<char>(cp);
        } else if (cp >= 0x10000) {
            unsigned v = cp - 0x10000;
            append_u16(out, 0xd800 | (v >> 10));
            append_u16(out, 0xdc00 | (v & 0x3ff));
        } else {
            append_u16(out, cp);
        }
    }
    out += '"';
}

inline void canonical(std::string& out, const json& v) {
    switch (v.type()) {
        case json::value_t::null: out += "null"; break;
        case json::value_t::boolean: out += v.get<bool>() ? "true" : "false"; break;
        case json::value_t::number_integer: out += std::to_string(v.get<std::int64_t>()); break;
        case json::value_t::number_unsigned: out += std::to_string(v.get<std::uint64_t>()); break;
        case json::value_t::number_float: out += py_float_repr(v.get<double>()); break;
        case json::value_t::string: py_string(out, v.get_ref<const std::string&>()); break;
        case json::value_t::array: {
            out += '[';
            bool first = true;
            for (const auto& x : v) {
                if (!first) out += ',';
                first = false;
                canonical(out, x);
            }
            out += ']';
            break;
        }
        case json::value_t::object: {  // std::map: keys in UTF-8 byte order = code point order = Python's sort
            out += '{';
            bool first = true;
            for (auto it = v.begin(); it != v.end(); ++it) {
                if (!first) out += ',';
                first = false;
                py_string(out, it.key());
                out += ':';
                canonical(out, it.value());
            }
            out += '}';
            break;
        }
        default: throw ModelError("a manifest value JSON cannot hold");
    }
}

inline int depth_of(const json& root) {
    int deepest = 0;
    std::vector<std::pair<const json*, int>> stack{{&root, 1}};
    while (!stack.empty()) {
        auto [v, d] = stack.back();
        stack.pop_back();
        deepest = std::max(deepest, d);
        if (v->is_object() || v->is_array())
            for (const auto& x : *v) stack.emplace_back(&x, d + 1);
    }
    return deepest;
}

inline bool is_number(const json& v) { return v.is_number(); }  // nlohmann: booleans are not numbers
inline bool is_int(const json& v) { return v.is_number_integer(); }

inline std::string show(const json& v) {
    std::string s = v.dump();
    return s.size() <= 60 ? s : s.substr(0, 40) + "...";
}

inline std::string fmt_g(double v) {
    std::ostringstream os;
    os.precision(6);
    os << v;
    return os.str();
}

}  // namespace detail

/// json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False), byte for byte.
inline std::string canonical_json(const json& v) {
    std::string out;
    detail::canonical(out, v);
    return out;
}

// ------------------------------------------------------------------------------------- arrays

/// One array of an export: numpy dtype (kind 'f', 'i', 'u', 'b' and item size), shape, and
/// its values (little-endian C-order bytes, as numpy holds them).
struct Array {
    char kind = 'f';
    int itemsize = 8;
    std::vector<std::size_t> shape;
    std::vector<unsigned char> bytes;

    std::size_t size() const {
        std::size_t n = 1;
        for (auto s : shape) n *= s;
        return n;
    }
    std::size_t ndim() const { return shape.size(); }
    /// numpy's dtype.str: "<f8", "|b1", "<i8", ...
    std::string dtype_str() const {
        return std::string(itemsize == 1 ? "|" : "<") + kind + std::to_string(itemsize);
    }
    double as_double(std::size_t i) const {
        const unsigned char* p = bytes.data() + i * static_cast<std::size_t>(itemsize);
        switch (kind) {
            case 'f':
                if (itemsize == 8) { double d; std::memcpy(&d, p, 8); return d; }
                else { float f; std::memcpy(&f, p, 4); return f; }
            case 'b': return *p ? 1.0 : 0.0;
            case 'i': return static_cast<double>(as_int(i));
            default: return static_cast<double>(as_uint(i));
        }
    }
    std::int64_t as_int(std::size_t i) const {
        const unsigned char* p = bytes.data() + i * static_cast<std::size_t>(itemsize);
        if (kind == 'u') return static_cast<std::int64_t>(as_uint(i));
        switch (itemsize) {
            case 1: { std::int8_t v; std::memcpy(&v, p, 1); return v; }
            case 2: { std::int16_t v; std::memcpy(&v, p, 2); return v; }
            case 4: { std::int32_t v; std::memcpy(&v, p, 4); return v; }
            default: { std::int64_t v; std::memcpy(&v, p, 8); return v; }
        }
    }
    std::uint64_t as_uint(std::size_t i) const {
        const unsigned char* p = bytes.data() + i * static_cast<std::size_t>(itemsize);
        std::uint64_t v = 0;
        std::memcpy(&v, p, static_cast<std::size_t>(itemsize));  // little-endian host (checked on load)
        return v;
    }
};

namespace detail {

/// numpy dtype names revtool writes (str(dtype) in the manifest, dtype.str without byte order in
/// the export) -> (kind, itemsize). A byte order other than little-endian is not supported.
inline bool parse_dtype(const std::string& name, char& kind, int& itemsize) {
    static const std::map<std::string, std::pair<char, int>> names = {
        {"float64", {'f', 8}}, {"float32", {'f', 4}}, {"double", {'f', 8}}, {"d", {'f', 8}}, {"f", {'f', 4}},
        {"int64", {'i', 8}}, {"int32", {'i', 4}}, {"int16", {'i', 2}}, {"int8", {'i', 1}},
        {"uint64", {'u', 8}}, {"uint32", {'u', 4}}, {"uint16", {'u', 2}}, {"uint8", {'u', 1}},
        {"bool", {'b', 1}}, {"?", {'b', 1}}, {"b1", {'b', 1}}, {"|b1", {'b', 1}}};
    auto it = names.find(name);
    if (it != names.end()) {
        kind = it->second.first;
        itemsize = it->second.second;
        return true;
    }
    std::string s = name;
    if (!s.empty() && (s[0] == '<' || s[0] == '|' || s[0] == '=')) s.erase(0, 1);
    if (s.size() != 2 || std::string("fiu").find(s[0]) == std::string::npos) return false;
    int n = s[1] - '0';
    if (!(n == 1 || n == 2 || n == 4 || n == 8) || (s[0] == 'f' && n < 4)) return false;
    kind = s[0];
    itemsize = n;
    return true;
}

template <class T>
inline void put(std::vector<unsigned char>& out, T v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    out.insert(out.end(), b, b + sizeof(T));
}

inline std::string shape_repr(const std::vector<std::size_t>& shape) {
    std::string s = "[";
    for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
    return s + "]";
}

inline std::uint64_t max_array_bytes() {
    const char* text = std::getenv("REVTOOL_MAX_MODEL_BYTES");
    if (!text || !*text) return DEFAULT_MAX_ARRAY_BYTES;
    char* end = nullptr;
    unsigned long long v = std::strtoull(text, &end, 10);
    while (end && *end == ' ') ++end;
    if (!end || *end) throw ModelError(std::string("REVTOOL_MAX_MODEL_BYTES: expected a number of bytes, got '") + text + "'");
    return v;
}

}  // namespace detail

/// SHA-256 of an export's content (revtool.runtime.content_sha256): the manifest as canonical
/// JSON, then each array in name order as "\0name\0dtype\0[shape]\0" and its bytes (NaN canonical).
inline std::string content_sha256(const json& manifest, const std::map<std::string, Array>& arrays) {
    Sha256 h;
    h.update(canonical_json(manifest));
    for (const auto& [name, a] : arrays) {  // std::map: sorted by name (byte order = Python's sorted)
        std::string head = std::string(1, '\0') + name + '\0' + a.dtype_str() + '\0' + detail::shape_repr(a.shape) + '\0';
        h.update(head);
        if (a.kind == 'f') {
            std::vector<unsigned char> canon = a.bytes;
            for (std::size_t i = 0; i < a.size(); ++i) {
                unsigned char* p = canon.data() + i * static_cast<std::size_t>(a.itemsize);
                if (a.itemsize == 8) {
                    double d; std::memcpy(&d, p, 8);
                    if (std::isnan(d)) { std::uint64_t q = 0x7ff8000000000000ull; std::memcpy(p, &q, 8); }
                } else {
                    float f; std::memcpy(&f, p, 4);
                    if (std::isnan(f)) { std::uint32_t q = 0x7fc00000u; std::memcpy(p, &q, 4); }
                }
            }
            h.update(canon.data(), canon.size());
        } else {
            h.update(a.bytes.data(), a.bytes.size());
        }
    }
    return h.hexdigest();
}

// ------------------------------------------------------------------------------------- export

/// A verified export of any kind: its head fields, the model manifest and the arrays.
struct Export {
    std::string source;
    int version = 0;
    std::string kind;
    json manifest;
    std::map<std::string, Array> arrays;
};

namespace detail {

inline Array decode_array(const std::string& name, const json& spec, char kind, int itemsize,
                          const std::vector<std::size_t>& shape, const std::string& src) {
    std::string where = src + ": array '" + name + "'";
    if (!spec.is_object() || !spec.contains("data") || !spec["data"].is_array())
        throw ModelError(where + ": expected {\"dtype\", \"shape\", \"data\": [...]}");
    char gk = 0;
    int gs = 0;
    bool dt_ok = spec.contains("dtype") && spec["dtype"].is_string() && parse_dtype(spec["dtype"].get<std::string>(), gk, gs);
    json want_shape = json::array();
    for (auto s : shape) want_shape.push_back(s);
    bool shape_ok = spec.contains("shape") && spec["shape"] == want_shape;
    Array a;
    a.kind = kind;
    a.itemsize = itemsize;
    a.shape = shape;
    if (!dt_ok || gk != kind || gs != itemsize || !shape_ok)
        throw ModelError(where + ": is " + (spec.contains("dtype") ? show(spec["dtype"]) : "None") + " " +
                         (spec.contains("shape") ? show(spec["shape"]) : "None") + ", the manifest says " + a.dtype_str() +
                         " " + shape_repr(shape));
    const json& data = spec["data"];
    std::size_t n = a.size();
    if (data.size() != n)
        throw ModelError(where + ": holds " + std::to_string(data.size()) + " values for shape " + shape_repr(shape));
    a.bytes.reserve(n * static_cast<std::size_t>(itemsize));
    std::string bad = where + ": holds a value that is not a " + a.dtype_str();
    for (const auto& v : data) {
        if (kind == 'f') {
            double d;
            if (v.is_number_float()) d = v.get<double>();
            else if (v.is_number_unsigned()) d = static_cast<double>(v.get<std::uint64_t>());
            else if (v.is_number_integer()) d = static_cast<double>(v.get<std::int64_t>());
            else if (v.is_null()) d = std::numeric_limits<double>::quiet_NaN();
            else if (v.is_string() && v.get_ref<const std::string&>() == "inf") d = HUGE_VAL;
            else if (v.is_string() && v.get_ref<const std::string&>() == "-inf") d = -HUGE_VAL;
            else throw ModelError(bad);
            if (itemsize == 8) put(a.bytes, d);
            else put(a.bytes, static_cast<float>(d));
        } else if (kind == 'b') {
            if (!v.is_boolean()) throw ModelError(bad);
            a.bytes.push_back(v.get<bool>() ? 1 : 0);
        } else {
            if (!v.is_number_integer()) throw ModelError(bad);
            bool neg = !v.is_number_unsigned() && v.get<std::int64_t>() < 0;
            std::int64_t sv = neg ? v.get<std::int64_t>() : 0;
            std::uint64_t uv = neg ? 0 : v.get<std::uint64_t>();
            int bits = 8 * itemsize;
            bool fits;
            if (kind == 'i') {
                std::int64_t hi = bits == 64 ? std::numeric_limits<std::int64_t>::max() : (std::int64_t(1) << (bits - 1)) - 1;
                std::int64_t lo = bits == 64 ? std::numeric_limits<std::int64_t>::min() : -(std::int64_t(1) << (bits - 1));
                fits = neg ? sv >= lo : uv <= static_cast<std::uint64_t>(hi);
                if (!fits) throw ModelError(where + ": holds a value outside " + a.dtype_str());
                std::int64_t x = neg ? sv : static_cast<std::int64_t>(uv);
                switch (itemsize) {
                    case 1: put(a.bytes, static_cast<std::int8_t>(x)); break;
                    case 2: put(a.bytes, static_cast<std::int16_t>(x)); break;
                    case 4: put(a.bytes, static_cast<std::int32_t>(x)); break;
                    default: put(a.bytes, x);
                }
            } else {
                std::uint64_t hi = bits == 64 ? std::numeric_limits<std::uint64_t>::max() : (std::uint64_t(1) << bits) - 1;
                if (neg || uv > hi) throw ModelError(where + ": holds a value outside " + a.dtype_str());
                switch (itemsize) {
                    case 1: put(a.bytes, static_cast<std::uint8_t>(uv)); break;
                    case 2: put(a.bytes, static_cast<std::uint16_t>(uv)); break;
                    case 4: put(a.bytes, static_cast<std::uint32_t>(uv)); break;
                    default: put(a.bytes, uv);
                }
            }
        }
    }
    return a;
}

inline bool valid_version(const json& v, int& major) {
    if (!v.is_string()) return false;
    const std::string& s = v.get_ref<const std::string&>();
    int parts = 0;
    std::size_t i = 0;
    while (i <= s.size()) {
        std::size_t j = i;
        while (j < s.size() && s[j] >= '0' && s[j] <= '9') ++j;
        if (j == i) return false;
        if (parts == 0) major = std::atoi(s.substr(i, j - i).c_str());
        ++parts;
        if (j == s.size()) break;
        if (s[j] != '.') return false;
        i = j + 1;
    }
    return parts == 3;
}

}  // namespace detail

/// Parse and verify an export held in ``text`` (revtool.runtime.read_any for a JSON export):
/// the export format and version, the model header, the declared arrays, every array's dtype,
/// shape and values, and the content checksum. ``allow_unsigned``: also a version-1 export
/// without a checksum (nothing then detects an edit).
inline Export parse_export(const std::string& text, const std::string& src, bool allow_unsigned = false) {
    {
        std::uint16_t probe = 1;
        unsigned char first;
        std::memcpy(&first, &probe, 1);
        if (first != 1) throw ModelError("revtool_runtime.hpp supports little-endian hosts only");
    }
    if (text.size() >= 2 && text[0] == 'P' && text[1] == 'K')
        throw ModelError(src + ": is a zip (a model file or an npz export); the C++ runtime reads the JSON export "
                               "(revtool export MODEL --format json)");
    std::size_t start = text.find_first_not_of(" \t\r\n");
    if (start == std::string::npos || text[start] != '{')
        throw ModelError(src + ": not a revtool model file or export (neither a zip nor a JSON object)");
    json head;
    try {
        head = json::parse(text);  // strict: no NaN/Infinity, UTF-8 checked
    } catch (const json::exception& e) {
        throw ModelError(src + ": damaged JSON export (" + e.what() + ")");
    }
    if (detail::depth_of(head) > MAX_JSON_DEPTH)
        throw ModelError(src + ": damaged JSON export (nested more than " + std::to_string(MAX_JSON_DEPTH) + " levels deep)");
    if (!head.is_object() || !head.contains("format") || head["format"] != EXPORT_FORMAT)
        throw ModelError(src + ": not a revtool export (format " +
                         (head.is_object() && head.contains("format") ? detail::show(head["format"]) : "None") +
                         ", expected 'revtool-export')");
    const json* ver = head.contains("version") ? &head["version"] : nullptr;
    if (!ver || !ver->is_number_integer() || ver->get<std::int64_t>() < 1)
        throw ModelError(src + ": unreadable revtool export version " + (ver ? detail::show(*ver) : "None") +
                         " (expected an integer >= 1)");
    if (ver->is_number_unsigned() && ver->get<std::uint64_t>() > static_cast<std::uint64_t>(EXPORT_VERSION))
        throw ModelError(src + ": revtool export version " + ver->dump() + " is newer than this runtime reads (" +
                         std::to_string(EXPORT_VERSION) + "); upgrade it");
    Export ex;
    ex.source = src;
    ex.version = static_cast<int>(ver->get<std::int64_t>());
    if (!head.contains("manifest") || !head["manifest"].is_object() || !head["manifest"].contains("format") ||
        head["manifest"]["format"] != MODEL_FORMAT) {
        std::string got = head.contains("manifest") && head["manifest"].is_object() && head["manifest"].contains("format")
                              ? detail::show(head["manifest"]["format"]) : "None";
        throw ModelError(src + ": not a revtool model file (format " + got + ")");
    }
    const json& manifest = head["manifest"];
    int major = 0;
    const json fv = manifest.contains("format_version") ? manifest["format_version"] : json();
    if (!detail::valid_version(fv, major))
        throw ModelError(src + ": unreadable format version " + detail::show(fv) + " (expected 'MAJOR.MINOR.PATCH')");
    if (major > MODEL_FORMAT_MAJOR)
        throw ModelError(src + ": model format " + fv.get<std::string>() + " is newer than this runtime reads; upgrade it");
    if (!manifest.contains("kind") || !manifest["kind"].is_string())
        throw ModelError(src + ": manifest field 'kind' must be a string");
    ex.kind = manifest["kind"].get<std::string>();
    if (!manifest.contains("arrays") || !manifest["arrays"].is_object())
        throw ModelError(src + ": manifest field 'arrays' must be an object {name: {dtype, shape}}");
    struct Decl { char kind; int itemsize; std::vector<std::size_t> shape; };
    std::map<std::string, Decl> declared;
    std::uint64_t total = 0, cap = detail::max_array_bytes();
    for (auto it = manifest["arrays"].begin(); it != manifest["arrays"].end(); ++it) {
        std::string where = src + ": manifest field 'arrays." + it.key() + "'";
        const json& spec = it.value();
        if (!spec.is_object() || !spec.contains("dtype") || !spec["dtype"].is_string() || !spec.contains("shape") ||
            !spec["shape"].is_array())
            throw ModelError(where + " must be {\"dtype\": str, \"shape\": [int, ...]}");
        Decl d{};
        if (spec["shape"].size() > 8) throw ModelError(where + ".shape must be a list of at most 8 integers >= 0");
        std::uint64_t count = 1;
        for (const auto& s : spec["shape"]) {
            if (!s.is_number_unsigned() && !(s.is_number_integer() && s.get<std::int64_t>() >= 0))
                throw ModelError(where + ".shape must be a list of at most 8 integers >= 0, got " + detail::show(spec["shape"]));
            std::uint64_t n = s.get<std::uint64_t>();
            d.shape.push_back(static_cast<std::size_t>(n));
            count = (n && count > cap / n) ? cap + 1 : count * n;
        }
        if (!detail::parse_dtype(spec["dtype"].get<std::string>(), d.kind, d.itemsize))
            throw ModelError(where + ".dtype: " + detail::show(spec["dtype"]) + " is not a plain numeric dtype this runtime reads");
        total += count * static_cast<std::uint64_t>(d.itemsize);
        if (count > cap || total > cap)
            throw ModelError(src + ": the manifest declares more than " + std::to_string(cap) +
                             " bytes of arrays, over the cap (REVTOOL_MAX_MODEL_BYTES raises it)");
        declared[it.key()] = d;
    }
    if (!head.contains("arrays") || !head["arrays"].is_object())
        throw ModelError(src + ": export field 'arrays' must be an object");
    const json& specs = head["arrays"];
    std::string extra, missing;
    for (auto it = specs.begin(); it != specs.end(); ++it)
        if (!declared.count(it.key())) extra += (extra.empty() ? "'" : ", '") + it.key() + "'";
    for (const auto& [name, d] : declared)
        if (!specs.contains(name)) missing += (missing.empty() ? "'" : ", '") + name + "'";
    if (!extra.empty() || !missing.empty())
        throw ModelError(src + ": export arrays differ from the manifest's (unexpected [" + extra + "], missing [" + missing + "])");
    for (const auto& [name, d] : declared)
        ex.arrays[name] = detail::decode_array(name, specs[name], d.kind, d.itemsize, d.shape, src);
    if (ex.version >= 2 || head.contains("sha256")) {
        std::string want = head.contains("sha256") && head["sha256"].is_string() ? head["sha256"].get<std::string>() : "";
        if (want != content_sha256(manifest, ex.arrays))
            throw ModelError(src + ": checksum mismatch: the export was modified or damaged");
    } else if (!allow_unsigned) {
        throw ModelError(src + ": export version " + std::to_string(ex.version) +
                         " has no checksum, so a modified file cannot be detected; refused (allow_unsigned=true reads it)");
    }
    ex.manifest = manifest;
    return ex;
}

/// Read and verify a JSON export (parse_export on the file's bytes).
inline Export read_export(const std::string& path, bool allow_unsigned = false) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw ModelError(path + ": no such file");
    in.seekg(0, std::ios::end);
    std::streamoff size = in.tellg();
    in.seekg(0, std::ios::beg);
    if (size < 0) throw ModelError(path + ": cannot read it");
    std::uint64_t cap = 4 * detail::max_array_bytes() + MAX_MANIFEST_BYTES;
    if (static_cast<std::uint64_t>(size) > cap)
        throw ModelError(path + ": " + std::to_string(size) + " bytes, over the cap of " + std::to_string(cap) +
                         " for an export (REVTOOL_MAX_MODEL_BYTES raises it)");
    std::string text(static_cast<std::size_t>(size), '\0');
    in.read(text.data(), size);
    if (in.gcount() != size) throw ModelError(path + ": cannot read it");
    return parse_export(text, path, allow_unsigned);
}

// ---------------------------------------------------------------------------------- distances

namespace detail {

/// numpy's pairwise summation of n contiguous doubles (numpy/_core/src/umath/loops_utils.h.src).
inline double pairwise_sum(const double* a, std::size_t n) {
    if (n < 8) {
        double res = 0.;
        for (std::size_t i = 0; i < n; ++i) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        for (int k = 0; k < 8; ++k) r[k] = a[k];
        std::size_t i = 8;
        for (; i < n - (n % 8); i += 8)
            for (int k = 0; k < 8; ++k) r[k] += a[i + static_cast<std::size_t>(k)];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) res += a[i];
        return res;
    }
    std::size_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

/// np.sum of a contiguous 1-D float64 array: the identity 0.0 plus the pairwise sum.
inline double np_sum(const double* a, std::size_t n) { return 0.0 + pairwise_sum(a, n); }

}  // namespace detail

/// The model's distance (revtool.distances.Distance): euclidean, sqeuclidean, manhattan, scaled.
class Distance {
public:
    Distance() = default;
    Distance(std::string name, std::vector<double> weights) : name_(std::move(name)), w_(std::move(weights)) {
        if (name_ != "euclidean" && name_ != "sqeuclidean" && name_ != "manhattan" && name_ != "scaled")
            throw ModelError("distance: unknown distance '" + name_ + "'");
        weighted_ = name_ == "scaled";
        abs_ = name_ == "manhattan";
        root_ = name_ == "euclidean" || name_ == "scaled";
    }
    const std::string& name() const { return name_; }

    /// d(a, b) over ``n`` channels: differences a - b, weighted (scaled), squared (or |.|),
    /// summed channel by channel (n <= 24) or by numpy's pairwise row sum (n > 24), sqrt.
    double operator()(const double* a, const double* b, std::size_t n, std::vector<double>& tmp) const {
        tmp.resize(n);
        for (std::size_t c = 0; c < n; ++c) {
            double t = a[c] - b[c];
            if (weighted_) t = t * w_[c];
            tmp[c] = abs_ ? std::fabs(t) : t * t;
        }
        double acc;
        if (n > static_cast<std::size_t>(ROW_MAJOR_CHANNELS)) {
            acc = detail::np_sum(tmp.data(), n);
        } else {
            acc = n ? tmp[0] : 0.0;
            for (std::size_t c = 1; c < n; ++c) acc = acc + tmp[c];
        }
        if (root_) acc = std::sqrt(acc);
        if (!std::isfinite(acc) && root_) acc = rescued(a, b, n);
        return acc;
    }

private:
    // Distances.rescued: a sum that overflowed, recomputed on rows scaled by a power of two.
    // (Only for states beyond ~1e150, which no loaded model holds; the rounding of this path may
    // differ from numpy's einsum by an ulp, far from any threshold a model uses.)
    double rescued(const double* a, const double* b, std::size_t n) const {
        double ma = 0, mb = 0, wmax = 1.0;
        for (std::size_t c = 0; c < n; ++c) {
            if (!std::isfinite(a[c]) || !std::isfinite(b[c])) return std::numeric_limits<double>::quiet_NaN();
            ma = std::max(ma, std::fabs(a[c]));
            mb = std::max(mb, std::fabs(b[c]));
            if (weighted_) wmax = std::max(wmax, w_[c]);
        }
        int e1, e2;
        std::frexp(std::max(ma, mb), &e1);
        std::frexp(wmax, &e2);
        int e = e1 + e2;
        double s = 0;
        for (std::size_t c = 0; c < n; ++c) {
            double t = (std::ldexp(a[c], -e) - std::ldexp(b[c], -e)) * (weighted_ ? w_[c] : 1.0);
            s = s + t * t;
        }
        return std::ldexp(std::sqrt(s), e);
    }
    std::string name_ = "euclidean";
    std::vector<double> w_;
    bool weighted_ = false, abs_ = false, root_ = true;
};

// ------------------------------------------------------------------------------- assessment

/// One answer of assess(state, action) (revtool.assessment.ModelFreeAssessment).
struct Assessment {
    double irreversibility = std::numeric_limits<double>::quiet_NaN();  ///< v_rev; NaN = no prediction
    int prediction = -1;             ///< -1 no prediction, 0 reversible, 1 irreversible (v_rev > eps_rev)
    std::vector<std::string> undo;   ///< the undo path: the reverse action, empty when there is none
    double threshold = 0;            ///< eps_rev
    std::size_t n_selected = 0;      ///< reversibilities with d_orig < eps_orig
    double reward = std::numeric_limits<double>::quiet_NaN();  ///< eps_rev - v_rev
    std::size_t contacts = 0;        ///< contact model: the action's remembered contacts (details["contacts"])
    bool has_prediction() const { return prediction >= 0; }
    bool irreversible() const { return prediction == 1; }
};

/// A reversibility model (kind "reversibility") loaded from its JSON export.
class ReversibilityModel {
public:
    static ReversibilityModel load(const std::string& path, bool allow_unsigned = false) {
        return from_export(read_export(path, allow_unsigned));
    }
    /// Validate a verified export's content (revtool.modelkinds.reversibility_content).
    static ReversibilityModel from_export(const Export& ex);

    Assessment assess(const std::vector<double>& state, const std::string& action) const {
        return assess_id(state, action_id(action));
    }
    Assessment assess(const std::vector<double>& state, int action) const { return assess_id(state, check_action(action)); }
    /// The first milestone's answer: (irreversibility, undo_path).
    std::pair<double, std::vector<std::string>> query(const std::vector<double>& state, const std::string& action) const {
        Assessment a = assess(state, action);
        return {a.irreversibility, a.undo};
    }
    std::pair<double, std::vector<std::string>> query(const std::vector<double>& state, int action) const {
        Assessment a = assess(state, action);
        return {a.irreversibility, a.undo};
    }

    const std::vector<std::string>& action_names() const { return names_; }
    const std::vector<std::string>& channels() const { return channels_; }
    const std::string& distance() const { return dist_.name(); }
    double eps_orig() const { return eps_orig_; }
    double eps_rev() const { return eps_rev_; }
    double power() const { return power_; }
    double scale() const { return scale_; }
    const std::string& predictor() const { return predictor_; }
    bool per_action() const { return !eps_rev_pa_.empty(); }
    /// eps_orig / eps_rev of an action id: its own for a per-action model (revtool.runtime eps_*_of).
    double eps_orig_of(std::size_t a) const { return eps_orig_pa_.empty() ? eps_orig_ : eps_orig_pa_.at(a); }
    double eps_rev_of(std::size_t a) const { return eps_rev_pa_.empty() ? eps_rev_ : eps_rev_pa_.at(a); }
    /// Reversibilities held (those loaded plus those observe() completed).
    std::size_t size() const { return m_; }
    /// Steps observed so far (the row of the next step).
    std::int64_t time() const { return time_; }

    /// Learn while acting (revtool.runtime.RuntimeModel.observe): record one executed step; a step
    /// that undoes the previous one of the same episode completes a reversibility (d_rev =
    /// d(state_after, previous state_before)), usable from the row after next. True when it did.
    bool observe(const std::vector<double>& before, const std::string& action, const std::vector<double>& after,
                 std::int64_t episode = 0) {
        return observe_id(before, action_id(action), after, episode);
    }
    bool observe(const std::vector<double>& before, int action, const std::vector<double>& after, std::int64_t episode = 0) {
        return observe_id(before, check_action(action), after, episode);
    }
    std::size_t action_id(const std::string& action) const {
        for (std::size_t i = 0; i < names_.size(); ++i)
            if (names_[i] == action) return i;
        std::string all;
        for (const auto& n : names_) all += (all.empty() ? "" : ", ") + n;
        throw ModelError("unknown action '" + action + "' (actions: " + all + ")");
    }

private:
    bool observe_id(const std::vector<double>& before, std::size_t a, const std::vector<double>& after, std::int64_t episode) {
        check_state(before);
        check_state(after);
        std::size_t d = channels_.size();
        bool formed = false;
        if (has_last_ && last_episode_ == episode && reverse_ids_[last_action_] == static_cast<std::int64_t>(a)) {
            std::vector<double> tmp;
            double dr = dist_(after.data(), last_before_.data(), d, tmp);
            s_init_.insert(s_init_.end(), last_before_.begin(), last_before_.end());
            d_rev_.push_back(dr);
            available_from_.push_back(time_ - 1 + AVAILABLE_LAG);
            rows_of_[last_action_].push_back(m_);
            ++m_;
            formed = true;
        }
        has_last_ = true;
        last_before_ = before;
        last_action_ = a;
        last_episode_ = episode;
        ++time_;
        return formed;
    }

    Assessment assess_id(const std::vector<double>& state, std::size_t a) const {
        std::size_t d = channels_.size();
        check_state(state);
        std::vector<std::pair<double, std::size_t>> sel;  // (d_orig, row), rows in order
        std::vector<double> tmp;
        const double eps_orig = eps_orig_of(a), eps_rev = eps_rev_of(a);
        for (std::size_t j : rows_of_[a]) {
            if (available_from_[j] > time_) continue;
            double dist = dist_(&s_init_[j * d], state.data(), d, tmp);
            if (dist < eps_orig) sel.emplace_back(dist, j);
        }
        Assessment out;
        out.threshold = eps_rev;
        out.n_selected = sel.size();
        std::int64_t r = reverse_ids_[a];
        if (r >= 0) out.undo.push_back(names_[static_cast<std::size_t>(r)]);
        if (sel.empty()) return out;
        std::stable_sort(sel.begin(), sel.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
        std::vector<double> w(sel.size()), wr(sel.size());
        for (std::size_t i = 0; i < sel.size(); ++i) {
            w[i] = std::pow(static_cast<double>(i + 1), -power_);
            wr[i] = w[i] * d_rev_[sel[i].second];
        }
        double v = detail::np_sum(wr.data(), wr.size()) / detail::np_sum(w.data(), w.size());
        out.irreversibility = v;
        out.prediction = std::isnan(v) ? -1 : (v > eps_rev ? 1 : 0);
        out.reward = eps_rev - v;
        return out;
    }

    std::size_t check_action(int action) const {
        if (action < 0 || static_cast<std::size_t>(action) >= names_.size())
            throw ModelError("action id " + std::to_string(action) + " outside 0.." + std::to_string(names_.size() - 1));
        return static_cast<std::size_t>(action);
    }
    void check_state(const std::vector<double>& state) const {
        if (state.size() != channels_.size())
            throw ModelError("state has " + std::to_string(state.size()) + " channel(s), the model expects " +
                             std::to_string(channels_.size()));
        for (double x : state)
            if (!std::isfinite(x)) throw ModelError("state contains NaN/inf");
    }

    std::vector<std::string> names_, channels_;
    std::vector<std::int64_t> reverse_ids_;
    std::vector<std::vector<std::size_t>> rows_of_;  // rows with a_fwd == a, in row order
    std::vector<double> s_init_, d_rev_;
    std::vector<double> eps_orig_pa_, eps_rev_pa_;  // per action id (model version 2); empty: one pair
    std::vector<std::int64_t> available_from_;       // row usable from step (0: loaded rows)
    Distance dist_;
    double eps_orig_ = 0, eps_rev_ = 0, power_ = 3, scale_ = 1;
    std::size_t m_ = 0;
    std::string predictor_ = "faithful";
    // observe(): rows seen, the last step (state before, action, episode)
    std::int64_t time_ = 0;
    bool has_last_ = false;
    std::vector<double> last_before_;
    std::size_t last_action_ = 0;
    std::int64_t last_episode_ = 0;
};

namespace detail {

/// Typed access to a manifest object; every error names the file and the field (modelkinds.Fields).
class Fields {
public:
    Fields(const json& doc, std::string src, std::string path = "") : doc_(doc), src_(std::move(src)), path_(std::move(path)) {
        if (!doc.is_object()) throw error("", "must be an object, got " + show(doc));
    }
    ModelError error(const std::string& key, const std::string& msg) const {
        std::string name = !path_.empty() && !key.empty() ? path_ + "." + key : (path_.empty() ? key : path_);
        return ModelError(name.empty() ? src_ + ": manifest " + msg : src_ + ": manifest field '" + name + "': " + msg);
    }
    bool contains(const std::string& k) const { return doc_.contains(k); }
    bool has(const std::string& k) const { return doc_.contains(k) && !doc_[k].is_null(); }
    const json& value(const std::string& k) const {
        if (!doc_.contains(k)) throw error(k, "missing");
        return doc_[k];
    }
    Fields sub(const std::string& k) const { return Fields(value(k), src_, path_.empty() ? k : path_ + "." + k); }
    double number(const std::string& k, bool positive = false, bool has_min = false, double minimum = 0,
                  const double* dflt = nullptr) const {
        if (!doc_.contains(k) && dflt) return *dflt;
        const json& v = value(k);
        if (!v.is_number()) throw error(k, "expected a number, got " + show(v));
        double x = v.get<double>();
        std::string bound = positive ? " > 0" : (has_min ? " >= " + fmt_g(minimum) : "");
        if (std::isnan(x) || std::isinf(x) || (positive && !(x > 0)) || (has_min && x < minimum))
            throw error(k, "expected a finite number" + bound + ", got " + show(v));
        return x;
    }
    std::int64_t integer(const std::string& k, std::int64_t minimum, std::int64_t dflt, bool has_dflt) const {
        if (!doc_.contains(k) && has_dflt) return dflt;
        const json& v = value(k);
        if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<std::int64_t>() < minimum) ||
            (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())))
            throw error(k, "expected an integer >= " + std::to_string(minimum) + ", got " + show(v));
        return v.get<std::int64_t>();
    }
    std::string string(const std::string& k, const std::vector<std::string>& choices, const char* dflt = nullptr) const {
        if (!doc_.contains(k) && dflt) return dflt;
        const json& v = value(k);
        bool ok = v.is_string() && (choices.empty() || std::find(choices.begin(), choices.end(), v.get<std::string>()) != choices.end());
        if (!ok) {
            std::string want = "a string";
            if (!choices.empty()) {
                want = "one of ";
                for (std::size_t i = 0; i < choices.size(); ++i) want += (i ? ", " : "") + choices[i];
            }
            throw error(k, "expected " + want + ", got " + show(v));
        }
        return v.get<std::string>();
    }
    const json& doc() const { return doc_; }
    const std::string& src() const { return src_; }
    const std::string& path() const { return path_; }

private:
    const json& doc_;
    std::string src_, path_;
};

inline const Array& array(const Export& ex, const std::string& name, const std::string& kinds,
                          const std::vector<long long>& shape, bool finite, bool has_lo, double lo, bool has_hi, double hi) {
    auto it = ex.arrays.find(name);
    if (it == ex.arrays.end()) throw ModelError(ex.source + ": damaged model file (array '" + name + "' is missing)");
    const Array& a = it->second;
    std::string where = ex.source + ": array '" + name + "'";
    if (kinds.find(a.kind) == std::string::npos)
        throw ModelError(where + " has dtype " + a.dtype_str() + ", expected " + (kinds == "f" ? "float" : (kinds == "b" ? "bool" : "int/uint")));
    bool ok = a.ndim() == shape.size();
    for (std::size_t i = 0; ok && i < shape.size(); ++i)
        if (shape[i] >= 0 && static_cast<long long>(a.shape[i]) != shape[i]) ok = false;
    if (!ok) {
        std::string w = "(";
        for (std::size_t i = 0; i < shape.size(); ++i) w += (i ? ", " : "") + (shape[i] < 0 ? std::string("N") : std::to_string(shape[i]));
        throw ModelError(where + " has shape " + shape_repr(a.shape) + ", expected " + w + (shape.size() == 1 ? ",)" : ")"));
    }
    std::size_t n = a.size(), bad = 0;
    if (a.kind == 'f' && finite) {
        for (std::size_t i = 0; i < n; ++i)
            if (!std::isfinite(a.as_double(i))) ++bad;
        if (bad) throw ModelError(where + " holds " + std::to_string(bad) + " non-finite value(s)");
    }
    for (std::size_t i = 0; i < n && (has_lo || has_hi); ++i) {
        bool out;
        if (a.kind == 'i') out = (has_lo && a.as_int(i) < lo) || (has_hi && a.as_int(i) > hi);
        else if (a.kind == 'u') out = (has_lo && static_cast<double>(a.as_uint(i)) < lo) || (has_hi && a.as_uint(i) > static_cast<std::uint64_t>(hi));
        else out = (has_lo && a.as_double(i) < lo) || (has_hi && a.as_double(i) > hi);
        if (out)
            throw ModelError(where + " holds " + fmt_g(a.as_double(i)) + " outside " + (has_lo ? fmt_g(lo) : "-inf") + ".." +
                             (has_hi ? fmt_g(hi) : "inf"));
    }
    return a;
}

}  // namespace detail

namespace detail {

/// The action set ``{"actions": [{name, vec}], "reverse": {name: name}}`` checked (modelkinds.Fields.action_set); its names.
inline std::vector<std::string> action_names(const Fields& f) {
    using detail::show;
    const std::string& src = f.src();
    Fields as = f.sub("actions");
    const json& acts = as.value("actions");
    if (!acts.is_array() || acts.empty()) throw as.error("actions", "expected a non-empty list of {name, vec}, got " + show(acts));
    std::vector<std::string> names;
    for (std::size_t i = 0; i < acts.size(); ++i) {
        Fields af(acts[i], src, as.path() + ".actions[" + std::to_string(i) + "]");
        names.push_back(af.string("name", {}));
        const json& vec = af.value("vec");
        bool ok = vec.is_array() && vec.size() == 2;
        for (std::size_t k = 0; ok && k < 2; ++k) ok = vec[k].is_number() && std::isfinite(vec[k].get<double>());
        if (!ok) throw af.error("vec", "expected two finite numbers [m_trans, m_rot], got " + show(vec));
    }
    for (std::size_t i = 0; i < names.size(); ++i)
        for (std::size_t j = i + 1; j < names.size(); ++j)
            if (names[i] == names[j]) throw as.error("actions", "duplicate action names");
    if (as.contains("reverse")) {
        const json& rev = as.value("reverse");
        bool ok = rev.is_object();
        if (ok)
            for (auto it = rev.begin(); it != rev.end(); ++it) {
                bool k_ok = std::find(names.begin(), names.end(), it.key()) != names.end();
                bool v_ok = it.value().is_string() && std::find(names.begin(), names.end(), it.value().get<std::string>()) != names.end();
                if (!k_ok || !v_ok) ok = false;
            }
        if (!ok) throw as.error("reverse", "expected an object mapping action names to action names, got " + show(rev));
    }
    return names;
}

/// ``reverse_ids``: n integers in -1..n-1.
inline std::vector<std::int64_t> reverse_ids_of(const Fields& f, std::size_t n) {
    const json& rids = f.value("reverse_ids");
    bool rid_ok = rids.is_array() && rids.size() == n;
    std::vector<std::int64_t> reverse_ids;
    for (std::size_t i = 0; rid_ok && i < n; ++i) {
        const json& v = rids[i];
        rid_ok = v.is_number_integer() && (v.is_number_unsigned() ? v.get<std::uint64_t>() <= n - 1
                                                                  : (v.get<std::int64_t>() >= -1 && v.get<std::int64_t>() <= static_cast<std::int64_t>(n) - 1));
        if (rid_ok) reverse_ids.push_back(v.get<std::int64_t>());
    }
    if (!rid_ok)
        throw f.error("reverse_ids", "expected " + std::to_string(n) + " integer(s) in -1.." + std::to_string(n - 1) + ", got " + show(rids));
    return reverse_ids;
}

/// ``channels``: a list of at least one string.
inline std::vector<std::string> channels_of(const Fields& f) {
    const json& ch = f.value("channels");
    bool ch_ok = ch.is_array() && !ch.empty();
    for (std::size_t i = 0; ch_ok && i < ch.size(); ++i) ch_ok = ch[i].is_string();
    if (!ch_ok) throw f.error("channels", "expected a list of at least 1 string(s), got " + show(ch));
    std::vector<std::string> channels;
    for (const auto& c : ch) channels.push_back(c.get<std::string>());
    return channels;
}

/// ``scale``: readings = metres x scale, in [MIN_SCALE, MAX_SCALE].
inline double scale_of(const Fields& f) {
    double scale = f.number("scale", true);
    if (!(scale >= MIN_SCALE && scale <= MAX_SCALE))
        throw f.error("scale", "expected a number in [1e-06, 1e+06], got " + show(f.value("scale")));
    return scale;
}

/// ``provenance.sources[i]``: path, sha256, format strings.
inline void check_provenance(const Fields& f) {
    if (!f.has("provenance")) return;
    Fields pv = f.sub("provenance");
    if (!pv.contains("sources")) return;
    const json& sources = pv.value("sources");
    if (!sources.is_array()) throw f.error("provenance.sources", "expected a list, got " + show(sources));
    for (std::size_t i = 0; i < sources.size(); ++i) {
        Fields sf(sources[i], f.src(), "provenance.sources[" + std::to_string(i) + "]");
        for (const char* key : {"path", "sha256", "format"}) sf.string(key, {});
    }
}

}  // namespace detail

inline ReversibilityModel ReversibilityModel::from_export(const Export& ex) {
    using detail::Fields;
    using detail::show;
    const std::string& src = ex.source;
    if (ex.kind == "contact")
        throw ModelError(src + ": holds a 'contact', expected a 'reversibility' model (a contact model: revtool::ContactModel runs it)");
    if (ex.kind != "reversibility")
        throw ModelError(src + ": holds a '" + ex.kind + "', expected a 'reversibility' model (the runtime assesses 'reversibility' "
                         "and 'contact' models)");
    const std::vector<std::string> predictors{"faithful", "noise-aware", "relevance", "per-action-thresholds", "per-action-robust"};
    auto per_action_predictor = [](const std::string& p) { return p == "per-action-thresholds" || p == "per-action-robust"; };
    const std::vector<std::string> distances{"euclidean", "sqeuclidean", "manhattan", "scaled"};
    Fields f(ex.manifest, src);
    std::int64_t version = f.integer("model_version", 1, 1, true);
    if (version > REVERSIBILITY_MODEL_VERSION)
        throw ModelError(src + ": reversibility model version " + std::to_string(version) +
                         " is newer than this runtime reads (" + std::to_string(REVERSIBILITY_MODEL_VERSION) + "); upgrade it");
    Fields pf = f.sub("params");
    std::string predictor = f.string("predictor", predictors, "faithful");
    std::string distance = f.string("distance", distances);
    Fields th = f.sub("thresholds");
    double eps_orig = th.sub("eps_orig").number("value", false, true, 0.0);
    double eps_rev = th.sub("eps_rev").number("value", false, true, 0.0);
    double power = f.number("power", true);
    std::vector<std::string> names = detail::action_names(f);
    std::size_t n = names.size();
    std::vector<std::int64_t> reverse_ids = detail::reverse_ids_of(f, n);
    std::vector<std::string> channels = detail::channels_of(f);
    std::size_t d = channels.size();
    double scale = detail::scale_of(f);
    // params (modelkinds.REVERSIBILITY_PARAMS): each optional, checked by type and range
    const json& p = pf.doc();
    for (const char* key : {"eps_orig", "eps_rev"})
        if (p.contains(key) && !(p[key].is_string() && p[key] == "auto")) {
            bool ok = p[key].is_number() && std::isfinite(p[key].get<double>()) && p[key].get<double>() > 0;
            if (!ok) throw pf.error(key, "expected 'auto' or a finite number > 0, got " + show(p[key]));
        }
    std::string p_distance = pf.string("distance", distances, "euclidean");
    std::string p_predictor = pf.string("predictor", predictors, "faithful");
    if (p.contains("exact") && !p["exact"].is_boolean()) throw pf.error("exact", "expected true or false, got " + show(p["exact"]));
    pf.string("method", {"fast", "naive"}, "fast");
    double three = 3.0;
    double p_power = pf.number("power", true, false, 0, &three);
    pf.integer("k", 1, 6, true);
    if (p.contains("weights") && !p["weights"].is_null()) {
        const json& w = p["weights"];
        bool ok = w.is_array() && w.size() == d;
        for (std::size_t i = 0; ok && i < w.size(); ++i) ok = w[i].is_number() && std::isfinite(w[i].get<double>()) && w[i].get<double>() >= 0;
        if (!ok) throw pf.error("weights", "expected null or " + std::to_string(d) + " finite number(s) >= 0 (one per channel), got " + show(w));
    }
    if (p.contains("scale") && !p["scale"].is_null()) {
        double s = pf.number("scale", true);
        if (!(s >= MIN_SCALE && s <= MAX_SCALE)) throw pf.error("scale", "expected a number in [1e-06, 1e+06], got " + show(p["scale"]));
    }
    if (f.has("metrics")) f.sub("metrics").integer("steps", 0, 0, true);
    detail::check_provenance(f);
    // what the manifest derives from params must agree with them
    if (f.contains("predictor") && p.contains("predictor") && predictor != p_predictor)
        throw f.error("predictor", "'" + predictor + "' contradicts params ('" + p_predictor + "'), from which it is derived");
    if (p.contains("distance")) {
        std::string want = predictor == "faithful" || per_action_predictor(predictor) ? p_distance : "scaled";
        if (distance != want) throw f.error("distance", "'" + distance + "' contradicts params ('" + want + "'), from which it is derived");
    }
    if (p.contains("power") && power != p_power)
        throw f.error("power", detail::fmt_g(power) + " contradicts params (" + detail::fmt_g(p_power) + "), from which it is derived");
    if (p.contains("eps_orig") && p["eps_orig"].is_number() && eps_orig != p["eps_orig"].get<double>())
        throw f.error("thresholds.eps_orig.value", "contradicts params, from which it is derived");
    if (p.contains("eps_rev") && p["eps_rev"].is_number() && eps_rev != p["eps_rev"].get<double>())
        throw f.error("thresholds.eps_rev.value", "contradicts params, from which it is derived");
    // per-action thresholds (model version 2): thresholds.per_action.<action>.eps_orig/eps_rev.value
    std::vector<double> pa_orig, pa_rev;
    if (!per_action_predictor(predictor)) {
        if (th.has("per_action"))
            throw th.error("per_action", "per-action thresholds in a '" + predictor + "' model (only per-action-thresholds, "
                                         "per-action-robust use them)");
    } else {
        if (version < 2)
            throw f.error("predictor", "'" + predictor + "' needs model_version 2 (per-action thresholds), the file says " +
                                           std::to_string(version));
        for (const char* key : {"eps_orig", "eps_rev"})
            if (p.contains(key) && !(p[key].is_string() && p[key] == "auto"))
                throw f.error(std::string("params.") + key, show(p[key]) + ": predictor '" + predictor +
                                                                "' chooses its thresholds per action ('auto')");
        Fields pa = th.sub("per_action");
        for (auto it = pa.doc().begin(); it != pa.doc().end(); ++it)
            if (std::find(names.begin(), names.end(), it.key()) == names.end())
                throw pa.error("", "names action(s) ['" + it.key() + "'] outside the model's actions");
        for (const auto& name : names) {
            Fields one = pa.sub(name);
            pa_orig.push_back(one.sub("eps_orig").number("value", false, true, 0.0));
            pa_rev.push_back(one.sub("eps_rev").number("value", false, true, 0.0));
        }
    }
    // arrays
    const long long D = static_cast<long long>(d), N = static_cast<long long>(n);
    const Array& s_init = detail::array(ex, "s_init", "f", {-1, D}, true, false, 0, false, 0);
    const long long M = static_cast<long long>(s_init.shape[0]);
    const Array& s_interim = detail::array(ex, "s_interim", "f", {M, D}, true, false, 0, false, 0);
    const Array& s_final = detail::array(ex, "s_final", "f", {M, D}, true, false, 0, false, 0);
    const Array& a_fwd = detail::array(ex, "a_fwd", "iu", {M}, false, true, 0, true, static_cast<double>(N - 1));
    detail::array(ex, "a_rev", "iu", {M}, false, true, 0, true, static_cast<double>(N - 1));
    detail::array(ex, "step", "iu", {M}, false, true, 0, false, 0);
    const Array& stored = detail::array(ex, "d_rev", "f", {M}, true, true, 0.0, false, 0);
    const Array& weights = detail::array(ex, "weights", "f", {D}, true, true, 0.0, false, 0);
    std::vector<double> w(d);
    double w_max = 1.0;
    for (std::size_t c = 0; c < d; ++c) w[c] = weights.as_double(c);
    if (distance == "scaled" && d) w_max = *std::max_element(w.begin(), w.end());
    // modelkinds._state_limit: no distance between two stored states (or queries of their size) overflows
    double reach = distance == "manhattan" ? MAX_DISTANCE / static_cast<double>(std::max<std::size_t>(d, 1))
                                           : std::sqrt(MAX_DISTANCE / static_cast<double>(std::max<std::size_t>(d, 1)));
    double limit = std::min(w_max > 0 ? reach / w_max : HUGE_VAL, MAX_DISTANCE) / 2.0;
    for (const auto& [name, arr] : {std::pair<const char*, const Array*>{"s_init", &s_init}, {"s_interim", &s_interim}, {"s_final", &s_final}})
        for (std::size_t i = 0; i < arr->size(); ++i)
            if (std::fabs(arr->as_double(i)) > limit)
                throw ModelError(src + ": array '" + name + "' holds " + detail::fmt_g(arr->as_double(i)) + ", beyond +-" +
                                 detail::fmt_g(limit) + ": larger states overflow the model's " + distance + " distance");
    ReversibilityModel m;
    m.names_ = names;
    m.channels_ = channels;
    m.reverse_ids_ = reverse_ids;
    m.dist_ = Distance(distance, distance == "scaled" ? w : std::vector<double>{});
    m.eps_orig_ = eps_orig;
    m.eps_rev_ = eps_rev;
    m.power_ = power;
    m.scale_ = scale;
    m.m_ = static_cast<std::size_t>(M);
    m.eps_orig_pa_ = pa_orig;
    m.eps_rev_pa_ = pa_rev;
    m.predictor_ = predictor;
    m.available_from_.assign(m.m_, 0);
    m.s_init_.resize(s_init.size());
    for (std::size_t i = 0; i < s_init.size(); ++i) m.s_init_[i] = s_init.as_double(i);
    std::vector<double> fin(s_final.size());
    for (std::size_t i = 0; i < fin.size(); ++i) fin[i] = s_final.as_double(i);
    // d_rev recomputed as d(s_final, s_init); the stored one must agree (rtol 1e-9 of the largest)
    m.d_rev_.resize(m.m_);
    std::vector<double> tmp;
    double dmax = 0;
    for (std::size_t j = 0; j < m.m_; ++j) {
        m.d_rev_[j] = m.dist_(&fin[j * d], &m.s_init_[j * d], d, tmp);
        if (!std::isfinite(m.d_rev_[j])) throw ModelError(src + ": overflow in d_rev");
        dmax = std::max(dmax, m.d_rev_[j]);
    }
    double tol = D_REV_RTOL * dmax + 1e-300;
    std::size_t bad = 0, first = 0;
    for (std::size_t j = 0; j < m.m_; ++j)
        if (!(std::fabs(stored.as_double(j) - m.d_rev_[j]) <= tol) && bad++ == 0) first = j;
    if (bad)
        throw ModelError(src + ": array 'd_rev' does not match d(s_init, s_final) under the model's " + distance + " distance in " +
                         std::to_string(bad) + " of " + std::to_string(m.m_) + " rows (row " + std::to_string(first) + ": stored " +
                         detail::fmt_g(stored.as_double(first)) + ", computed " + detail::fmt_g(m.d_rev_[first]) +
                         "); the arrays were edited or damaged");
    m.rows_of_.assign(n, {});
    for (std::size_t j = 0; j < m.m_; ++j) m.rows_of_[static_cast<std::size_t>(a_fwd.as_int(j))].push_back(j);
    (void)s_interim;
    return m;
}

/// A contact model (kind "contact", `revtool learn --assessor contact`) loaded from its JSON export:
/// revtool.runtime.RuntimeContactModel. Action a is predicted to touch something in state s when
/// some remembered contact of a has every near channel at least as close in s (s_c <= value_c + tol);
/// irreversibility 1.0 / 0.0 at CONTACT_THRESHOLD, NaN (prediction -1) while a was never executed;
/// undo = the reverse action; Assessment::contacts = the action's remembered contacts.
class ContactModel {
public:
    static ContactModel load(const std::string& path, bool allow_unsigned = false) {
        return from_export(read_export(path, allow_unsigned));
    }
    /// Validate a verified export's content (revtool.files.modelkinds.contact_content).
    static ContactModel from_export(const Export& ex);

    Assessment assess(const std::vector<double>& state, const std::string& action) const {
        return assess_id(state, action_id(action));
    }
    Assessment assess(const std::vector<double>& state, int action) const { return assess_id(state, check_action(action)); }
    std::pair<double, std::vector<std::string>> query(const std::vector<double>& state, const std::string& action) const {
        Assessment a = assess(state, action);
        return {a.irreversibility, a.undo};
    }
    /// Learn while acting (RuntimeContactModel.add): one executed step and whether it touched something.
    void observe(const std::vector<double>& state, const std::string& action, bool contact) {
        add_id(state, action_id(action), contact);
    }
    void observe(const std::vector<double>& state, int action, bool contact) { add_id(state, check_action(action), contact); }

    const std::vector<std::string>& action_names() const { return names_; }
    const std::vector<std::string>& channels() const { return channels_; }
    double scale() const { return scale_; }
    double near() const { return near_; }
    double tol() const { return tol_; }
    /// Remembered contacts of an action id.
    std::size_t contacts(std::size_t a) const { return rows_.at(a).size() / (channels_.empty() ? 1 : channels_.size()); }
    std::size_t action_id(const std::string& action) const {
        for (std::size_t i = 0; i < names_.size(); ++i)
            if (names_[i] == action) return i;
        std::string all;
        for (const auto& n : names_) all += (all.empty() ? "" : ", ") + n;
        throw ModelError("unknown action '" + action + "' (actions: " + all + ")");
    }

private:
    // rows_[a]: the remembered contacts of a, D values each, +inf for the far channels
    bool hits(const std::vector<double>& state, std::size_t a) const {
        std::size_t d = channels_.size();
        const std::vector<double>& rows = rows_[a];
        for (std::size_t r = 0; r * d < rows.size(); ++r) {
            bool all = true;
            for (std::size_t c = 0; all && c < d; ++c) all = state[c] <= rows[r * d + c] + tol_;
            if (all) return true;
        }
        return false;
    }
    Assessment assess_id(const std::vector<double>& state, std::size_t a) const {
        check_state(state);
        Assessment out;
        out.threshold = CONTACT_THRESHOLD;
        out.contacts = contacts(a);
        std::int64_t r = reverse_ids_[a];
        if (r >= 0) out.undo.push_back(names_[static_cast<std::size_t>(r)]);
        if (executed_[a] == 0) return out;  // never executed: no prediction
        bool hit = hits(state, a);
        out.irreversibility = hit ? 1.0 : 0.0;
        out.prediction = hit ? 1 : 0;
        return out;
    }
    void add_id(const std::vector<double>& state, std::size_t a, bool contact) {
        check_state(state);
        ++executed_[a];
        if (!contact) return;
        ++felt_[a];
        if (hits(state, a)) return;  // already predicted: nothing new
        double closest = *std::min_element(state.begin(), state.end());
        for (double x : state) rows_[a].push_back(x <= closest + near_ ? x : HUGE_VAL);
    }
    std::size_t check_action(int action) const {
        if (action < 0 || static_cast<std::size_t>(action) >= names_.size())
            throw ModelError("action id " + std::to_string(action) + " outside 0.." + std::to_string(names_.size() - 1));
        return static_cast<std::size_t>(action);
    }
    void check_state(const std::vector<double>& state) const {
        if (state.size() != channels_.size())
            throw ModelError("state has " + std::to_string(state.size()) + " channel(s), the contact model expects " +
                             std::to_string(channels_.size()));
        for (double x : state)
            if (!std::isfinite(x)) throw ModelError("state contains NaN/inf");
    }

    std::vector<std::string> names_, channels_;
    std::vector<std::int64_t> reverse_ids_, executed_, felt_;
    std::vector<std::vector<double>> rows_;
    double scale_ = 1, near_ = 0, tol_ = 0;
};

inline ContactModel ContactModel::from_export(const Export& ex) {
    using detail::Fields;
    using detail::show;
    const std::string& src = ex.source;
    if (ex.kind != "contact")
        throw ModelError(src + ": holds a '" + ex.kind + "', expected a 'contact' model" +
                         (ex.kind == "reversibility" ? " (a reversibility model: revtool::ReversibilityModel runs it)" : ""));
    Fields f(ex.manifest, src);
    std::int64_t version = f.integer("model_version", 1, 0, false);
    if (version > CONTACT_MODEL_VERSION)
        throw ModelError(src + ": contact model version " + std::to_string(version) + " is newer than this runtime reads (" +
                         std::to_string(CONTACT_MODEL_VERSION) + "); upgrade it");
    std::vector<std::string> names = detail::action_names(f);
    std::size_t n = names.size();
    std::vector<std::int64_t> reverse_ids = detail::reverse_ids_of(f, n);
    const json& acts = f.sub("actions").doc();
    for (std::size_t i = 0; i < n; ++i) {  // reverse_ids is derived from actions.reverse
        std::int64_t want = -1;
        if (acts.contains("reverse") && acts["reverse"].contains(names[i])) {
            std::string r = acts["reverse"][names[i]].get<std::string>();
            want = static_cast<std::int64_t>(std::find(names.begin(), names.end(), r) - names.begin());
        }
        if (reverse_ids[i] != want) throw f.error("reverse_ids", "contradicts actions.reverse, from which it is derived");
    }
    std::vector<std::string> channels = detail::channels_of(f);
    std::size_t d = channels.size();
    double scale = detail::scale_of(f);
    Fields p = f.sub("params");
    double near = p.number("near", false, true, 0.0);
    double tol = p.number("tol", false, true, 0.0);
    p.string("source", {"auto", "bumper", "stall"});
    for (const char* key : {"labels", "metrics"})
        if (f.has(key)) f.sub(key);
    detail::check_provenance(f);
    const long long D = static_cast<long long>(d), N = static_cast<long long>(n);
    const Array& value = detail::array(ex, "contact_value", "f", {-1, D}, true, false, 0, false, 0);
    const long long M = static_cast<long long>(value.shape[0]);
    const Array& mask = detail::array(ex, "contact_near", "b", {M, D}, false, false, 0, false, 0);
    const Array& action = detail::array(ex, "contact_action", "iu", {M}, false, true, 0, true, static_cast<double>(N - 1));
    const Array& executed = detail::array(ex, "executed", "iu", {N}, false, true, 0, false, 0);
    const Array& felt = detail::array(ex, "felt", "iu", {N}, false, true, 0, false, 0);
    ContactModel m;
    m.names_ = names;
    m.channels_ = channels;
    m.reverse_ids_ = reverse_ids;
    m.scale_ = scale;
    m.near_ = near;
    m.tol_ = tol;
    m.rows_.assign(n, {});
    for (std::size_t j = 0; j < static_cast<std::size_t>(M); ++j) {
        double closest = HUGE_VAL;
        bool any = false;
        for (std::size_t c = 0; c < d; ++c)
            if (mask.as_double(j * d + c) != 0.0) {
                any = true;
                closest = std::min(closest, value.as_double(j * d + c));
            }
        if (!any)
            throw ModelError(src + ": array 'contact_near': row " + std::to_string(j) +
                             " has no near channel (the closest reading is always near)");
        std::vector<double>& rows = m.rows_[static_cast<std::size_t>(action.as_int(j))];
        for (std::size_t c = 0; c < d; ++c) {
            bool is_near = mask.as_double(j * d + c) != 0.0;
            double v = value.as_double(j * d + c);
            if (is_near && v > closest + near)
                throw ModelError(src + ": array 'contact_value': row " + std::to_string(j) + " has a near channel farther than "
                                 "params.near (" + detail::fmt_g(near) + ") from its closest reading; the arrays were edited or damaged");
            rows.push_back(is_near ? v : HUGE_VAL);
        }
    }
    for (std::size_t i = 0; i < n; ++i) {
        m.executed_.push_back(executed.as_int(i));
        m.felt_.push_back(felt.as_int(i));
        std::int64_t remembered = static_cast<std::int64_t>(m.contacts(i));
        if (!(remembered <= m.felt_[i] && m.felt_[i] <= m.executed_[i]))
            throw ModelError(src + ": action '" + names[i] + "': " + std::to_string(remembered) + " remembered, " +
                             std::to_string(m.felt_[i]) + " felt, " + std::to_string(m.executed_[i]) +
                             " executed contacts (each at most the next); the arrays were edited or damaged");
    }
    return m;
}

}  // namespace revtool
