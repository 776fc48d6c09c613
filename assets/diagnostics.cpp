#include "assets/diagnostics.hpp"

namespace traverse {

std::string format(const Diagnostic& d) {
    std::string out = d.file.empty() ? std::string("<input>") : d.file;
    if (d.line > 0) {
        out += ':' + std::to_string(d.line);
        if (d.column > 0) out += ':' + std::to_string(d.column);
    }
    if (!d.where.empty()) out += ": at " + d.where;
    out += ": " + d.message;
    return out;
}

}  // namespace traverse
