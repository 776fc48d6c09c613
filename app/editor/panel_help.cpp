// The help window: keyboard shortcuts and what the mouse does.
#include "app/editor/gui.hpp"

#include <imgui.h>

namespace traverse::editor {

const std::vector<Shortcut>& shortcuts() {
    static const std::vector<Shortcut> k = {
        {"Ctrl+Z", "undo"},
        {"Ctrl+Shift+Z, Ctrl+Y", "redo"},
        {"G", "goto tool: a click on the terrain appends the TURN and ARC that reach it"},
        {"M", "measure tool: two clicks give distance, height difference and slope"},
        {"K", "keep-out tool: drag a zone's vertex"},
        {"Esc", "navigate tool: left drag orbits"},
        {"right / middle drag", "pan"},
        {"mouse wheel", "zoom"},
        {"1, 2, 3", "top, oblique, chase view"},
        {"Space", "play / pause the drive"},
        {"Delete", "delete the selected command"},
        {"F1, H", "this help"},
    };
    return k;
}

void draw_help_window(EditorGui& gui) {
    ImGui::SetNextWindowSize(ImVec2(520, 340), ImGuiCond_FirstUseEver);
    ImGui::Begin("Help", &gui.state().show_help, ImGuiWindowFlags_NoSavedSettings);
    if (ImGui::BeginTable("keys", 2, ImGuiTableFlags_RowBg)) {
        for (const Shortcut& s : shortcuts()) {
            ImGui::TableNextRow();
            ImGui::TableNextColumn();
            ImGui::TextUnformatted(s.keys);
            ImGui::TableNextColumn();
            ImGui::TextWrapped("%s", s.what);
        }
        ImGui::EndTable();
    }
    ImGui::TextWrapped("Scripts: traverse-editor --headless --script FILE [SCENARIO] runs the same actions "
                       "without a window (see the README).");
    ImGui::End();
}

}  // namespace traverse::editor
