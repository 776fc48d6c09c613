// Model versus measurement: the telemetry compared with the drive shown (error
// plots along the drive), the ranked candidate effects of a diagnosis with an
// "add and fit" button each, and the chart of the error falling over the
// steps of the investigation. Uses sim/compare, sim/diagnose and sim/fit
// through the session.
#include "app/editor/gui.hpp"

#include <imgui.h>

namespace traverse::editor {

void draw_measurement_panel(EditorGui& gui, Session& s) {
    if (!s.has_world()) return;
    if (!ImGui::CollapsingHeader("Model vs measurement", ImGuiTreeNodeFlags_DefaultOpen)) return;
    const Document& d = s.document();
    if (!d.telemetry) {
        ImGui::TextWrapped("Load telemetry (Files, left) to compare the model with the measured drive.");
        return;
    }
    const auto res = s.result();
    if (res && res->comparison) {
        const Comparison& c = *res->comparison;
        ImGui::Text("RMS position %.3f m, final %.3f m", c.overall.position_m.rms, std::abs(c.overall.position_m.final));
        ImGui::Text("RMS heading %.2f deg over %d rows", rad_to_deg(c.overall.heading_rad.rms), c.overall.samples);
        std::vector<float> pos, along, cross, heading;
        for (const AlignedRow& r : c.rows) {
            if (r.outlier) continue;
            pos.push_back(float(r.position_m));
            along.push_back(float(r.along_m));
            cross.push_back(float(r.cross_m));
            heading.push_back(float(rad_to_deg(r.heading_rad)));
        }
        const float w = ImGui::GetContentRegionAvail().x;
        if (!pos.empty()) {
            ImGui::PlotLines("##pos", pos.data(), int(pos.size()), 0, "position error, m", 0.0f, FLT_MAX, ImVec2(w, 50));
            ImGui::PlotLines("##along", along.data(), int(along.size()), 0, "along-track, m", FLT_MAX, FLT_MAX, ImVec2(w, 40));
            ImGui::PlotLines("##cross", cross.data(), int(cross.size()), 0, "cross-track, m", FLT_MAX, FLT_MAX, ImVec2(w, 40));
            ImGui::PlotLines("##head", heading.data(), int(heading.size()), 0, "heading error, deg", FLT_MAX, FLT_MAX,
                             ImVec2(w, 40));
        }
        if (!c.unmatched.empty()) ImGui::TextColored(ImVec4(1, 0.4f, 0.3f, 1), "%zu rows after the model stopped",
                                                     c.unmatched.size());
    } else {
        ImGui::TextDisabled("comparing...");
    }
    const Investigation& inv = s.investigation();
    ImGui::BeginDisabled(inv.running);
    if (ImGui::Button("Diagnose")) {
        Action a;
        a.kind = Action::Kind::Diagnose;
        gui.act(s, a);
    }
    ImGui::SameLine();
    if (ImGui::Button("Refit model")) {
        Action a;
        a.kind = Action::Kind::Fit;
        gui.act(s, a);
    }
    ImGui::EndDisabled();
    if (inv.running) {
        ImGui::SameLine();
        ImGui::TextColored(ImVec4(1, 0.85f, 0.35f, 1), "%s...", inv.running_what.c_str());
    }
    if (inv.diagnosis) {
        const Diagnosis& dg = *inv.diagnosis;
        ImGui::TextWrapped("%s", inv.last_message.empty() ? dg.finding.c_str() : inv.last_message.c_str());
        if (ImGui::BeginTable("candidates", 3, ImGuiTableFlags_RowBg | ImGuiTableFlags_BordersInnerH)) {
            ImGui::TableSetupColumn("effect", ImGuiTableColumnFlags_WidthStretch);
            ImGui::TableSetupColumn("better", ImGuiTableColumnFlags_WidthFixed, 48);
            ImGui::TableSetupColumn("", ImGuiTableColumnFlags_WidthFixed, 70);
            for (size_t i = 0; i < dg.candidates.size() && i < 8; ++i) {
                const Candidate& c = dg.candidates[i];
                ImGui::PushID(int(i));
                ImGui::TableNextRow();
                ImGui::TableNextColumn();
                if (c.significant) ImGui::TextColored(ImVec4(0.5f, 1, 0.5f, 1), "%s", c.effect.c_str());
                else ImGui::TextUnformatted(c.effect.c_str());
                if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", c.verdict.c_str());
                ImGui::TableNextColumn();
                ImGui::Text("%.0f%%", 100.0 * c.improvement);
                ImGui::TableNextColumn();
                ImGui::BeginDisabled(inv.running);
                if (ImGui::SmallButton("add+fit")) {
                    Action a;
                    a.kind = Action::Kind::Fit;
                    a.name = c.add;
                    gui.act(s, a);
                }
                ImGui::EndDisabled();
                ImGui::PopID();
            }
            ImGui::EndTable();
        }
    }
    if (!inv.history.empty()) {
        std::vector<float> rms;
        for (const InvestigationStep& h : inv.history) rms.push_back(float(h.rms_position_m));
        ImGui::PlotHistogram("##history", rms.data(), int(rms.size()), 0, "RMS position error by step, m", 0.0f, FLT_MAX,
                             ImVec2(ImGui::GetContentRegionAvail().x, 60));
        for (const InvestigationStep& h : inv.history)
            ImGui::BulletText("%s: %.3f m, %.2f deg", h.label.c_str(), h.rms_position_m, h.rms_heading_deg);
    }
    if (!inv.last_message.empty() && !inv.diagnosis) ImGui::TextWrapped("%s", inv.last_message.c_str());
}

}  // namespace traverse::editor
