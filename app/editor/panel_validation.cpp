// Validation: the current drive's stops, violations and warnings, and the
// flight rules its events do not judge (keep-in corridors, the goal), always
// visible; a click puts the timeline at the entry and selects its command.
#include "app/editor/gui.hpp"

#include "assets/check_io.hpp"
#include "assets/trajectory_io.hpp"

#include <imgui.h>

namespace traverse::editor {

namespace {
// A click on an entry: the timeline at its sample, its command selected.
void go_to(EditorGui& gui, Session& s, const Rehearsal& r, size_t sample, int command) {
    const double t_end = r.samples.empty() ? 0.0 : r.samples.back().time_s;
    Action a;
    a.kind = Action::Kind::Scrub;
    a.value = t_end > 0 && sample < r.samples.size() ? r.samples[sample].time_s / t_end : 1.0;
    gui.act(s, a);
    Action sel;
    sel.kind = Action::Kind::Select;
    sel.index = command + 1;
    gui.act(s, sel);
}
}  // namespace

void draw_validation_panel(EditorGui& gui, Session& s) {
    if (!s.has_world()) return;
    if (!ImGui::CollapsingHeader("Validation", ImGuiTreeNodeFlags_DefaultOpen)) return;
    const Rehearsal* r = s.current();
    if (!r) {
        ImGui::TextDisabled("rehearsing...");
        return;
    }
    int shown = 0;
    for (const Event& e : r->events) {
        if (e.kind == Event::Kind::Info) continue;
        ++shown;
        const bool bad = e.kind == Event::Kind::Stop || e.kind == Event::Kind::Violation;
        ImGui::PushID(shown);
        ImGui::PushStyleColor(ImGuiCol_Text, bad ? IM_COL32(255, 90, 80, 255) : IM_COL32(240, 200, 90, 255));
        char head[96];
        std::snprintf(head, sizeof head, "%s %s, %s:", bad ? (e.kind == Event::Kind::Stop ? "STOP" : "VIOLATION") : "warning",
                      e.code.c_str(), e.command < 0 ? "start" : ("command " + std::to_string(e.command + 1)).c_str());
        const std::string text = event_text(e, FrameConvention::Site);
        if (ImGui::Selectable(head, false)) go_to(gui, s, *r, e.sample, e.command);
        ImGui::PopStyleColor();
        ImGui::Indent();
        ImGui::TextWrapped("%s", text.c_str());  // the whole message, wrapped to the panel
        ImGui::Unindent();
        ImGui::PopID();
    }
    // The flight rules the events do not judge: keep-in corridors and the goal.
    const auto res = s.result();
    for (const RuleViolation& v : res->rule_violations) {
        ++shown;
        ImGui::PushID(shown);
        ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(255, 90, 80, 255));
        char head[96];
        std::snprintf(head, sizeof head, "VIOLATION %s, %s:", v.code.c_str(),
                      v.command < 0 ? "start" : ("command " + std::to_string(v.command + 1)).c_str());
        if (ImGui::Selectable(head, false)) go_to(gui, s, *r, v.sample, v.command);
        ImGui::PopStyleColor();
        ImGui::Indent();
        ImGui::TextWrapped("%s", violation_text(v, FrameConvention::Site).c_str());
        ImGui::Unindent();
        ImGui::PopID();
    }
    if (shown == 0) {
        ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(120, 220, 120, 255));
        ImGui::TextUnformatted(r->completed ? "clean: no violations" : "stopped");
        ImGui::PopStyleColor();
    }
}

}  // namespace traverse::editor
