// revtool_assess MODEL.json STATES.csv > DECISIONS.csv
//
// STATES.csv: a header line, then one query per row: the state's values (one column per model
// channel, in the model's channel order) and a column named "action" (an action name or id),
// anywhere in the row. Output, one line per query after the header
// "row,irreversibility,decision,undo,n_selected": the row number (0-based), v_rev (%.17g, "nan"
// without a prediction), decision "irreversible" | "reversible" | "no-prediction", the undo action
// (empty when there is none) and the number of reversibilities selected. A contact model (kind
// "contact") answers in the same form: irreversibility 1 (contact predicted) or 0, "nan" before
// the action was ever executed, and the last column "contacts" (the action's remembered contacts)
// instead of "n_selected". Errors: one "error: ..." line on stderr and exit 1 (2 for wrong usage).
#include "revtool_runtime.hpp"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> out;
    std::string cell;
    std::istringstream in(line);
    while (std::getline(in, cell, ',')) {
        while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
        std::size_t s = cell.find_first_not_of(' ');
        out.push_back(s == std::string::npos ? "" : cell.substr(s));
    }
    if (!line.empty() && line.back() == ',') out.emplace_back();
    return out;
}

template <class Model>
int assess_all(const Model& model, const char* states_path, const char* last_column) {
    std::ifstream in(states_path);
    if (!in) throw revtool::ModelError(std::string(states_path) + ": no such file");
    std::string line;
    if (!std::getline(in, line)) throw revtool::ModelError(std::string(states_path) + ": empty (expected a header line)");
    std::vector<std::string> header = split(line);
    std::size_t action_col = header.size();
    for (std::size_t i = 0; i < header.size(); ++i)
        if (header[i] == "action") action_col = i;
    if (action_col == header.size()) throw revtool::ModelError(std::string(states_path) + ": no column named 'action'");
    if (header.size() - 1 != model.channels().size())
        throw revtool::ModelError(std::string(states_path) + ": " + std::to_string(header.size() - 1) +
                                  " state column(s), the model has " + std::to_string(model.channels().size()) + " channel(s)");
    std::string out = std::string("row,irreversibility,decision,undo,") + last_column + "\n";
    std::vector<double> state(model.channels().size());
    char buf[64];
    for (std::size_t row = 0; std::getline(in, line); ++row) {
        if (line.empty() || line == "\r") { --row; continue; }
        std::vector<std::string> cells = split(line);
        std::string where = std::string(states_path) + ": row " + std::to_string(row);
        if (cells.size() != header.size())
            throw revtool::ModelError(where + ": " + std::to_string(cells.size()) + " cells, the header has " + std::to_string(header.size()));
        std::size_t k = 0;
        for (std::size_t i = 0; i < cells.size(); ++i) {
            if (i == action_col) continue;
            char* end = nullptr;
            state[k++] = std::strtod(cells[i].c_str(), &end);
            if (cells[i].empty() || *end) throw revtool::ModelError(where + ": not a number: '" + cells[i] + "'");
        }
        const std::string& act = cells[action_col];
        bool numeric = !act.empty() && act.find_first_not_of("0123456789") == std::string::npos;
        bool is_name = false;
        for (const auto& n : model.action_names()) is_name = is_name || n == act;
        revtool::Assessment a = (numeric && !is_name) ? model.assess(state, std::stoi(act)) : model.assess(state, act);
        if (a.has_prediction()) std::snprintf(buf, sizeof buf, "%.17g", a.irreversibility);
        else std::snprintf(buf, sizeof buf, "nan");
        std::size_t count = std::string(last_column) == "contacts" ? a.contacts : a.n_selected;
        out += std::to_string(row) + "," + buf + "," +
               (!a.has_prediction() ? "no-prediction" : (a.irreversible() ? "irreversible" : "reversible")) + "," +
               (a.undo.empty() ? "" : a.undo[0]) + "," + std::to_string(count) + "\n";
        if (out.size() > (1u << 20)) { std::fwrite(out.data(), 1, out.size(), stdout); out.clear(); }
    }
    std::fwrite(out.data(), 1, out.size(), stdout);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: revtool_assess MODEL.json STATES.csv > DECISIONS.csv\n");
        return 2;
    }
    try {
        revtool::Export ex = revtool::read_export(argv[1]);
        if (ex.kind == "contact") return assess_all(revtool::ContactModel::from_export(ex), argv[2], "contacts");
        return assess_all(revtool::ReversibilityModel::from_export(ex), argv[2], "n_selected");
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
}
