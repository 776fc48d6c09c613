// Files: open a scenario or a session, load any one input into it, save what
// the session holds; recent files. Typed paths (and files dropped onto the window).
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
    ImGui::InputTextWithHint("##save", "save as (path without extension)", &ui.save_path);
    const char* what[] = {"sequence", "scenario", "model", "session"};
    const char* ext[] = {".seq", ".json", ".model.json", ".session.json"};
    for (int k = 0; k < 4; ++k) {
        if (k) ImGui::SameLine();
        if (ImGui::SmallButton((std::string("Save ") + what[k]).c_str()) && !ui.save_path.empty()) {
            Action a;
            a.kind = Action::Kind::Save;
            a.what = what[k];
            a.path = ui.save_path + ext[k];
            gui.act(s, a);
        }
    }
    ImGui::Separator();
}

}  // namespace traverse::editor
