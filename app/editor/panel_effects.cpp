// Slip and effects: each catalogue effect on or off with sliders for its
// parameters (a drag is one undo step), a custom formula with its error shown
// in place, and the switch between the drive with and without the model.
#include "app/editor/gui.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

namespace traverse::editor {

void draw_effects_panel(EditorGui& gui, Session& s) {
    GuiState& ui = gui.state();
    if (!s.has_world()) return;
    if (!ImGui::CollapsingHeader("Slip and effects", ImGuiTreeNodeFlags_DefaultOpen)) return;
    const Document& d = s.document();
    bool slip = d.slip;
    if (ImGui::Checkbox("drive with the model (slip)", &slip)) {
        Action a;
        a.kind = Action::Kind::Slip;
        a.flag = slip;
        gui.act(s, a);
    }
    if (s.result() && !s.result()->model_error.empty()) {
        ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(255, 90, 80, 255));
        ImGui::TextWrapped("model: %s", s.result()->model_error.c_str());
        ImGui::PopStyleColor();
    }
    const std::vector<std::string> labels = s.effect_labels();
    // The catalogue's effects (custom ones are listed after).
    for (const EffectInfo& info : effect_catalogue()) {
        if (std::string(info.name) == "custom") continue;
        ImGui::PushID(info.name);
        int index = -1;
        for (size_t i = 0; i < labels.size(); ++i)
            if (labels[i] == info.name) index = int(i);
        bool on = index >= 0;
        if (ImGui::Checkbox(info.name, &on)) {
            Action a;
            a.kind = on ? Action::Kind::EffectOn : Action::Kind::EffectOff;
            a.name = info.name;
            gui.act(s, a);
        }
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", info.mechanism);
        if (index >= 0) {
            ImGui::Indent();
            for (const auto& [name, value] : d.model.effects[index].params) {
                float lo = -1.0f, hi = 1.0f;
                const char* unit = "";
                for (const ParamInfo& p : info.params)
                    if (name == p.name) {
                        lo = float(std::max(p.min_value, -1e3));
                        hi = float(std::min(p.max_value, 1e3));
                        unit = p.unit;
                    }
                if (!std::isfinite(lo) || !std::isfinite(hi) || hi <= lo) lo = -1, hi = 1;
                float v = float(value);
                ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x * 0.55f);
                if (ImGui::SliderFloat(name.c_str(), &v, lo, hi, "%.4g")) {
                    Action a;
                    a.kind = Action::Kind::Param;
                    a.name = labels[index] + "." + name;
                    a.value = v;
                    a.merge_key = "param " + a.name;
                    gui.act(s, a);
                }
                if (*unit && ImGui::IsItemHovered()) ImGui::SetTooltip("%s", unit);
            }
            ImGui::Unindent();
        }
        ImGui::PopID();
    }
    for (size_t i = 0; i < labels.size(); ++i) {
        if (d.model.effects[i].effect != "custom") continue;
        ImGui::PushID(int(i) + 1000);
        ImGui::Text("custom %s: %s = %s", labels[i].c_str(), d.model.effects[i].target.c_str(),
                    d.model.effects[i].formula.c_str());
        ImGui::SameLine();
        if (ImGui::SmallButton("off")) {
            Action a;
            a.kind = Action::Kind::EffectOff;
            a.name = labels[i];
            gui.act(s, a);
        }
        for (const auto& [name, value] : d.model.effects[i].params) {
            double v = value;
            ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x * 0.55f);
            if (ImGui::InputDouble(name.c_str(), &v, 0.001, 0.01, "%.5g")) {
                Action a;
                a.kind = Action::Kind::Param;
                a.name = labels[i] + "." + name;
                a.value = v;
                a.merge_key = "param " + a.name;
                gui.act(s, a);
            }
        }
        ImGui::PopID();
    }
    ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x - 44);
    ImGui::InputText("##custom", &ui.custom_formula);
    ImGui::SameLine();
    if (ImGui::Button("Add")) {
        Action a;
        a.kind = Action::Kind::EffectOn;
        a.name = ui.custom_formula;
        const ActionResult r = s.apply(a);
        ui.custom_error = r.ok ? "" : r.message;
    }
    if (!ui.custom_error.empty()) {
        ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(255, 90, 80, 255));
        ImGui::TextWrapped("%s", ui.custom_error.c_str());
        ImGui::PopStyleColor();
    }
}

}  // namespace traverse::editor
