// Files: open a scenario or a session, load any one input into it, save what
// the session holds (with no path typed, to the files it opened); recent
// files. Typed paths (and files dropped onto the window). And the question
// asked when the window is closed with unsaved edits.
#include "app/editor/gui.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

namespace traverse::editor {

void draw_files_panel(EditorGui& gui, Session& s) {
    GuiState& ui = gui.state();
    if (!ImGui::CollapsingHeader("Files", s.has_world() ? 0 : ImGuiTreeNodeFlags_DefaultOpen)) return;
    static const char* kKinds[] = {"scenario", "terrain", "rover", "sequence", "keepout", "materials", "model", "telemetry"};
    for (int k = 0; k < 8; ++k) {
        ImGui::PushID(k);
        ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x - 60);
        ImGui::InputTextWithHint("##path", kKinds[k], &ui.paths[k]);
        ImGui::SameLine();
        if (ImGui::Button(k == 0 ? "Open" : "Load", ImVec2(52, 0)) && !ui.paths[k].empty()) {
            Action a;
            a.kind = k == 0 ? Action::Kind::Open : Action::Kind::Load;
            a.what = kKinds[k];
            a.path = ui.paths[k];
            gui.act(s, a);
        }
        ImGui::PopID();
    }
    if (!ui.recent.empty() && ImGui::TreeNode("Recent files")) {
        for (size_t i = 0; i < ui.recent.size(); ++i) {
            const std::string path = ui.recent[i];  // a copy: opening reorders the list
            if (ImGui::Selectable(path.c_str())) {
                Action a;
                const bool scenario = path.size() > 5 && path.compare(path.size() - 5, 5, ".json") == 0;
                a.kind = scenario ? Action::Kind::Open : Action::Kind::Load;
                a.what = path.ends_with(".csv") ? "telemetry" : path.ends_with(".seq") ? "sequence"
                         : path.ends_with(".geojson")                                  ? "keepout"
                                                                                       : "scenario";
                a.path = path;
                gui.act(s, a);
            }
        }
        ImGui::TreePop();
    }
    ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x);
    ImGui::InputTextWithHint("##save", "save as (path without extension; empty: the opened files)", &ui.save_path);
    const char* what[] = {"sequence", "scenario", "model", "session"};
    const char* ext[] = {".seq", ".json", ".model.json", ".session.json"};
    for (int k = 0; k < 4; ++k) {
        if (k) ImGui::SameLine();
        if (!ImGui::SmallButton((std::string("Save ") + what[k]).c_str())) continue;
        if (ui.save_path.empty()) {
            save_to_default(gui, s, what[k]);
        } else {
            Action a;
            a.kind = Action::Kind::Save;
            a.what = what[k];
            a.path = ui.save_path + ext[k];
            gui.act(s, a);
        }
    }
    if (s.unsaved()) {
        std::string parts;
        for (const std::string& p : s.unsaved_parts()) parts += (parts.empty() ? "" : ", ") + p;
        ImGui::TextColored(ImVec4(1.0f, 0.8f, 0.3f, 1.0f), "unsaved: %s", parts.c_str());
    }
    ImGui::Separator();
}

void save_to_default(EditorGui& gui, Session& s, const std::string& what) {
    const std::string path = s.default_save_path(what);
    if (path.empty()) {
        gui.state().status = "save " + what + ": this session opened no " + what + " file; type a path to save it to";
        s.info(gui.state().status);
        return;
    }
    Action a;
    a.kind = Action::Kind::Save;
    a.what = what;
    a.path = path;
    gui.act(s, a);  // the log says "saved WHAT PATH" (or why not)
}

std::string window_title(const Session& s) {
    std::string t = "Traverse editor";
    if (!s.scenario_path().empty()) t += " - " + s.scenario_path();
    if (s.unsaved()) t += " *";
    return t;
}

void draw_close_dialog(EditorGui& gui, Session& s) {
    GuiState& ui = gui.state();
    if (!ImGui::IsPopupOpen("Unsaved changes")) ImGui::OpenPopup("Unsaved changes");
    if (!ImGui::BeginPopupModal("Unsaved changes", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) return;
    std::string parts;
    for (const std::string& p : s.unsaved_parts()) parts += (parts.empty() ? "" : ", ") + p;
    const bool as_session = !s.default_save_path("session").empty();
    const std::string target = s.default_save_path(as_session ? "session" : "scenario");
    ImGui::Text("Unsaved changes: %s.", parts.c_str());
    ImGui::Text("Save writes the %s %s.", as_session ? "session" : "scenario", target.c_str());
    if (!ui.status.empty()) ImGui::TextColored(ImVec4(1.0f, 0.4f, 0.4f, 1.0f), "%s", ui.status.c_str());
    if (ImGui::Button("Save", ImVec2(90, 0))) {
        save_to_default(gui, s, as_session ? "session" : "scenario");
        if (!s.unsaved()) {
            ui.close_confirmed = true;
            ImGui::CloseCurrentPopup();
        }
    }
    ImGui::SameLine();
    if (ImGui::Button("Discard", ImVec2(90, 0))) {
        ui.close_confirmed = true;
        ImGui::CloseCurrentPopup();
    }
    ImGui::SameLine();
    if (ImGui::Button("Cancel", ImVec2(90, 0)) || ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape))) {
        ui.close_requested = false;
        ui.status.clear();
        ImGui::CloseCurrentPopup();
    }
    ImGui::EndPopup();
}

}  // namespace traverse::editor
