// CTest unit tests of revtool_runtime.hpp: SHA-256 vectors, canonical JSON (Python's json.dumps),
// the content checksum of a Python-written export, a hand-computed assessment, load errors.
// Usage: revtool_runtime_tests DIR (DIR/data/tiny.json from make_fixture.py).
#include "revtool_runtime.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

static int failures = 0;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        if (!(cond)) {                                                                 \
            std::fprintf(stderr, "FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);      \
            ++failures;                                                                \
        }                                                                              \
    } while (0)

static void expect_error(const std::string& what, const std::function<void()>& fn, const std::string& needle) {
    try {
        fn();
        std::fprintf(stderr, "FAIL %s: no ModelError\n", what.c_str());
        ++failures;
    } catch (const revtool::ModelError& e) {
        if (std::string(e.what()).find(needle) == std::string::npos) {
            std::fprintf(stderr, "FAIL %s: message '%s' lacks '%s'\n", what.c_str(), e.what(), needle.c_str());
            ++failures;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "FAIL %s: not a ModelError: %s\n", what.c_str(), e.what());
        ++failures;
    }
}

static std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}


static std::string edited(const std::string& text, const std::function<void(revtool::json&)>& edit, bool sign) {
    revtool::json doc = revtool::json::parse(text);
    edit(doc);
    if (sign) {
        // recompute the checksum over the edited content (as a forger with the tool would)
        revtool::json d2 = doc;
        d2["version"] = 1;
        d2.erase("sha256");
        revtool::Export ex = revtool::parse_export(d2.dump(), "x", true);
        doc["sha256"] = revtool::content_sha256(ex.manifest, ex.arrays);
    }
    return doc.dump();
}

int main(int argc, char** argv) {
    std::string dir = argc > 1 ? argv[1] : ".";
    // SHA-256 (FIPS 180-2 examples)
    CHECK(revtool::sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(revtool::sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(revtool::sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
          "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    CHECK(revtool::sha256_hex(std::string(1000000, 'a')) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
    {
        revtool::Sha256 h;  // the same digest fed in pieces across block boundaries
        std::string s(200, 'x');
        for (std::size_t i = 0; i < s.size(); i += 7) h.update(s.substr(i, 7));
        CHECK(h.hexdigest() == revtool::sha256_hex(s));
    }
    // canonical JSON = json.dumps(sort_keys=True, separators=(",", ":")) (expected text from Python)
    {
        auto doc = revtool::json::parse(
            R"({"b": [1e16, 1e15, 0.0001, 1e-05, 0.1, -0.0, 123.456, 1.5e300, 5e-324, 9007199254740992, -7, true, null],)"
            "\"a\xc3\xa9\": \"\xf0\x9f\x98\x80\x7f\\n\\\"\\\\\", \"Z\": {}}");
        std::string want =
            R"({"Z":{},"a\u00e9":"\ud83d\ude00\u007f\n\"\\","b":[1e+16,1000000000000000.0,0.0001,1e-05,0.1,-0.0,123.456,1.5e+300,5e-324,9007199254740992,-7,true,null]})";
        CHECK(revtool::canonical_json(doc) == want);
    }
    // a Python-written export: the content checksum verifies; the hand-computed assessment
    std::string path = dir + "/data/tiny.json";
    std::string text = slurp(path);
    CHECK(!text.empty());
    revtool::ReversibilityModel m = revtool::ReversibilityModel::load(path);
    CHECK(m.channels().size() == 2 && m.action_names().size() == 3 && m.size() == 5);
    {
        // F rows 0, 1 within eps_orig 2.5 of (0.2, 0.1) (0.2236, 0.8062; row 2 at 2.907 is not):
        // v_rev = (1*1 + 2/8) / (1 + 1/8) = 1.25 / 1.125
        revtool::Assessment a = m.assess({0.2, 0.1}, "F");
        CHECK(a.n_selected == 2);
        CHECK(a.irreversibility == 1.25 / 1.125);
        CHECK(a.prediction == 0 && !a.irreversible() && a.has_prediction());
        CHECK(a.undo.size() == 1 && a.undo[0] == "B");
        CHECK(std::fabs(a.reward - (1.2 - 1.25 / 1.125)) < 1e-15);
        revtool::Assessment b = m.assess({0.6, 0.0}, "B");  // B's one row: d_rev 0.5
        CHECK(b.irreversibility == 0.5 && b.prediction == 0 && b.undo[0] == "F");
        revtool::Assessment far = m.assess({20.0, 20.0}, 0);  // nothing within eps_orig: no prediction
        CHECK(std::isnan(far.irreversibility) && far.prediction == -1 && far.n_selected == 0);
        revtool::Assessment none = m.assess({0.0, 0.0}, "S");  // no reversibility, no reverse
        CHECK(none.prediction == -1 && none.undo.empty());
        auto q = m.query({0.2, 0.1}, "F");
        CHECK(q.first == 1.25 / 1.125 && q.second == std::vector<std::string>{"B"});
        revtool::Assessment hi = m.assess({0.0, 2.9}, "F");  // row 2 (d_rev 4) first, then row 0 (1): > 1.2
        CHECK(hi.prediction == 1 && hi.irreversibility > 1.2);
    }
    // query errors
    expect_error("width", [&] { m.assess({1.0}, "F"); }, "state has 1 channel(s), the model expects 2");
    expect_error("nan", [&] { m.assess({NAN, 0.0}, "F"); }, "NaN/inf");
    expect_error("action", [&] { m.assess({0.0, 0.0}, "X"); }, "unknown action 'X'");
    expect_error("action id", [&] { m.assess({0.0, 0.0}, 7); }, "outside 0..2");
    // load errors
    auto load = [](const std::string& t) { return revtool::ReversibilityModel::from_export(revtool::parse_export(t, "t.json")); };
    expect_error("missing file", [&] { revtool::ReversibilityModel::load(dir + "/data/nope.json"); }, "no such file");
    expect_error("zip", [&] { load("PK\x03\x04rest"); }, "the C++ runtime reads the JSON export");
    expect_error("not json", [&] { load("hello"); }, "neither a zip nor a JSON object");
    expect_error("damaged", [&] { load(text.substr(0, text.size() / 2)); }, "damaged JSON export");
    expect_error("format", [&] { load(edited(text, [](revtool::json& d) { d["format"] = "other"; }, false)); }, "not a revtool export");
    expect_error("newer", [&] { load(edited(text, [](revtool::json& d) { d["version"] = 3; }, false)); }, "newer than this runtime reads");
    expect_error("version", [&] { load(edited(text, [](revtool::json& d) { d["version"] = "2"; }, false)); }, "unreadable revtool export version");
    expect_error("model format", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["format_version"] = "2.0.0"; }, false)); },
                 "model format 2.0.0 is newer");
    expect_error("checksum", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["d_rev"]["data"][0] = 1.5; }, false)); },
                 "checksum mismatch");
    expect_error("checksum manifest", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["note"] = "x"; }, false)); },
                 "checksum mismatch");
    expect_error("unsigned", [&] { load(edited(text, [](revtool::json& d) { d["version"] = 1; d.erase("sha256"); }, false)); },
                 "has no checksum");
    expect_error("missing array", [&] { load(edited(text, [](revtool::json& d) { d["arrays"].erase("step"); }, false)); },
                 "missing ['step']");
    expect_error("shape", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["weights"]["shape"] = {3}; }, false)); },
                 "the manifest says <f8 [2]");
    expect_error("count", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["weights"]["data"].push_back(1.0); }, false)); },
                 "holds 3 values for shape [2]");
    expect_error("value type", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["a_fwd"]["data"][0] = 0.5; }, false)); },
                 "not a <i8");
    // content checks behind a valid checksum (a forged but re-signed file)
    expect_error("d_rev edited", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["d_rev"]["data"][0] = 1.5; }, true)); },
                 "does not match d(s_init, s_final)");
    expect_error("action id range", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["a_fwd"]["data"][0] = 3; }, true)); },
                 "array 'a_fwd' holds 3 outside 0..2");
    expect_error("eps", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["thresholds"]["eps_rev"]["value"] = -1; }, true)); },
                 "thresholds.eps_rev.value");
    expect_error("contradiction", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["distance"] = "manhattan"; }, true)); },
                 "contradicts params");
    expect_error("kind", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["kind"] = "qtable"; }, true)); },
                 "expected a 'reversibility' model");
    expect_error("inf state", [&] { load(edited(text, [](revtool::json& d) { d["arrays"]["s_init"]["data"][0] = "inf"; }, true)); },
                 "non-finite");
    expect_error("scale", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["scale"] = 1e9; }, true)); }, "field 'scale'");
    expect_error("reverse_ids", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["reverse_ids"] = {1, 0}; }, true)); },
                 "field 'reverse_ids'");
    expect_error("deep", [&] {
        load(edited(text, [](revtool::json& d) {
            revtool::json x = 1;
            for (int i = 0; i < 40; ++i) x = revtool::json::array({x});
            d["manifest"]["deep"] = x;
        }, false));
    }, "nested more than 32");
    // per-action thresholds (model version 2): each action's own eps_orig / eps_rev
    {
        auto per_action = [](revtool::json& d) {
            auto& m = d["manifest"];
            m["model_version"] = 2;
            m["predictor"] = "per-action-thresholds";
            m["params"]["predictor"] = "per-action-thresholds";
            m["params"]["eps_orig"] = "auto";
            m["params"]["eps_rev"] = "auto";
            m["thresholds"]["per_action"] = {{"F", {{"eps_orig", {{"value", 0.5}}}, {"eps_rev", {{"value", 0.9}}}}},
                                             {"B", {{"eps_orig", {{"value", 2.5}}}, {"eps_rev", {{"value", 0.1}}}}},
                                             {"S", {{"eps_orig", {{"value", 1.0}}}, {"eps_rev", {{"value", 1.0}}}}}};
        };
        revtool::ReversibilityModel pa = load(edited(text, per_action, true));
        CHECK(pa.per_action() && pa.eps_rev_of(0) == 0.9 && pa.eps_orig_of(1) == 2.5);
        revtool::Assessment a = pa.assess({0.2, 0.1}, "F");  // only row 0 within F's 0.5: v_rev 1 > 0.9
        CHECK(a.n_selected == 1 && a.irreversibility == 1.0 && a.prediction == 1 && a.threshold == 0.9);
        revtool::Assessment b = pa.assess({0.6, 0.0}, "B");  // 0.5 > B's 0.1
        CHECK(b.prediction == 1 && b.threshold == 0.1);
        expect_error("per-action missing", [&] {
            load(edited(text, [&](revtool::json& d) { per_action(d); d["manifest"]["thresholds"]["per_action"].erase("S"); }, true));
        }, "thresholds.per_action.S");
        expect_error("per-action in v1", [&] {
            load(edited(text, [&](revtool::json& d) { per_action(d); d["manifest"]["model_version"] = 1; }, true));
        }, "needs model_version 2");
        expect_error("per-action in faithful", [&] {
            load(edited(text, [&](revtool::json& d) {
                per_action(d);
                d["manifest"]["predictor"] = "faithful";
                d["manifest"]["params"]["predictor"] = "faithful";
            }, true));
        }, "per-action thresholds in a 'faithful' model");
        expect_error("model version 3", [&] { load(edited(text, [](revtool::json& d) { d["manifest"]["model_version"] = 3; }, true)); },
                     "reversibility model version 3 is newer");
    }
    // observe: learning while acting (a reversibility usable from the row after next)
    {
        revtool::ReversibilityModel o = revtool::ReversibilityModel::load(path);
        CHECK(!o.observe({5.0, 5.0}, "F", {5.0, 6.0}));
        CHECK(o.observe({5.0, 6.0}, "B", {5.0, 5.5}));  // undoes F: s_init (5, 5), d_rev 0.5, usable from row 3
        CHECK(o.size() == 6 && o.time() == 2);
        CHECK(o.assess({5.0, 5.0}, "F").prediction == -1);
        CHECK(!o.observe({5.0, 5.5}, "S", {5.0, 5.5}, 1));
        CHECK(o.time() == 3);
        revtool::Assessment a = o.assess({5.0, 5.0}, "F");
        CHECK(a.n_selected == 1 && a.irreversibility == 0.5);
        CHECK(!o.observe({5.0, 5.5}, "F", {5.0, 6.5}, 1) && !o.observe({5.0, 6.5}, "B", {5.0, 5.5}, 2));  // another episode
    }
    // the re-signed but unedited document loads (the forging helper itself is right)
    CHECK(load(edited(text, [](revtool::json&) {}, true)).size() == 5);
    if (failures) {
        std::fprintf(stderr, "%d failure(s)\n", failures);
        return 1;
    }
    std::printf("all runtime tests passed\n");
    return 0;
}
