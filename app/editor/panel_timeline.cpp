// The timeline: scrub and play the drive; the readout at the cursor (pose,
// tilt, rocker and bogies, wheel contacts, flags); the message log.
#include "app/editor/gui.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

namespace traverse::editor {

void draw_timeline_panel(EditorGui& gui, Session& s, double dt_s) {
    GuiState& ui = gui.state();
    const Rehearsal* r = s.current();
    const double t_end = r && !r->samples.empty() ? r->samples.back().time_s : 0.0;
    if (ui.playing && t_end > 0) {
        double f = s.scrub() + dt_s * ui.play_speed / t_end;
        if (f >= 1.0) f = 1.0, ui.playing = false;
        Action a;
        a.kind = Action::Kind::Scrub;
        a.value = f;
        s.apply(a);
    }
    if (ImGui::Button(ui.playing ? "Pause" : "Play")) {
        if (!ui.playing && s.scrub() >= 1.0) {
            Action a;
            a.kind = Action::Kind::Scrub;
            a.value = 0.0;
            s.apply(a);
        }
        ui.playing = !ui.playing;
    }
    ImGui::SameLine();
    ImGui::SetNextItemWidth(90);
    ImGui::SliderFloat("speed", &ui.play_speed, 0.5f, 50.0f, "x%.1f", ImGuiSliderFlags_Logarithmic);
    ImGui::SameLine();
    float f = float(s.scrub());
    ImGui::SetNextItemWidth(ImGui::GetContentRegionAvail().x * 0.6f);
    char fmt[64];
    std::snprintf(fmt, sizeof fmt, "t = %.1f s of %.1f s", s.scrub() * t_end, t_end);
    if (ImGui::SliderFloat("##scrub", &f, 0.0f, 1.0f, fmt)) {
        Action a;
        a.kind = Action::Kind::Scrub;
        a.value = f;
        s.apply(a);
    }
    ImGui::SameLine();
    ImGui::Checkbox("two views", &ui.second_viewport);
    ImGui::SameLine();
    ImGui::Checkbox("contours", &ui.contours);
    ImGui::SameLine();
    int colour = int(s.colouring());
    ImGui::SetNextItemWidth(90);
    if (ImGui::Combo("colour", &colour, "shaded\0slope\0material\0")) {
        Action a;
        a.kind = Action::Kind::Colour;
        a.what = colour == 0 ? "shaded" : colour == 1 ? "slope" : "material";
        gui.act(s, a);
    }
    ImGui::SameLine();
    if (ImGui::SmallButton("Help (F1)")) ui.show_help = !ui.show_help;
    // Snapshot: the viewport (full resolution, no level of detail) or the whole window, at any size.
    ImGui::SetNextItemWidth(180);
    ImGui::InputText("##snap", &ui.snapshot_path);
    ImGui::SameLine();
    ImGui::SetNextItemWidth(110);
    int size[2] = {ui.snapshot_w, ui.snapshot_h};
    if (ImGui::InputInt2("##snapsize", size)) ui.snapshot_w = size[0], ui.snapshot_h = size[1];
    ImGui::SameLine();
    ImGui::Checkbox("viewport only", &ui.snapshot_viewport);
    ImGui::SameLine();
    const bool png = ui.snapshot_path.size() > 4 && ui.snapshot_path.compare(ui.snapshot_path.size() - 4, 4, ".png") == 0;
    ImGui::BeginDisabled(!png);
    if (ImGui::SmallButton("Snapshot")) ui.snapshot_requested = true;
    ImGui::EndDisabled();
    if (!png) {
        ImGui::SameLine();
        ImGui::TextDisabled("(name it FILE.png)");
    }

    ImGui::Columns(2, "readout", false);
    if (const Sample* at = s.scrub_sample()) {
        const RoverState& st = at->state;
        ImGui::Text("command %d  progress %.0f%%  distance %.2f m", at->command + 1, 100.0 * at->progress, at->distance_m);
        ImGui::Text("x %.3f  y %.3f  z %.3f m  yaw %.1f deg", st.pose.x_m, st.pose.y_m, st.z_m, rad_to_deg(st.pose.yaw_rad));
        const double tilt = rad_to_deg(std::acos(std::clamp(std::cos(st.roll_rad) * std::cos(st.pitch_rad), -1.0, 1.0)));
        ImGui::Text("roll %.1f  pitch %.1f  tilt %.1f deg", rad_to_deg(st.roll_rad), rad_to_deg(st.pitch_rad), tilt);
        ImGui::Text("rocker %.1f  bogie L %.1f  R %.1f deg", rad_to_deg(st.rocker_rad), rad_to_deg(st.bogie_left_rad),
                    rad_to_deg(st.bogie_right_rad));
        std::string contacts;
        static const char* kWheel[] = {"lf", "lm", "lr", "rf", "rm", "rr"};
        for (int w = 0; w < kWheels; ++w) contacts += std::string(kWheel[w]) + ((at->contact_mask >> w) & 1 ? "* " : "- ");
        ImGui::Text("wheels %s  clearance %.2f m", contacts.c_str(), at->clearance_m);
        const std::string flags = flag_names(at->flags);
        ImGui::Text("flags %s", flags.empty() ? "none" : flags.c_str());
    } else {
        ImGui::TextDisabled(s.has_world() ? "rehearsing..." : "no scenario");
    }
    ImGui::Text("frame %.0f ms (scene %.0f, draw %.0f)  rehearsal %.0f ms", ui.last_frame_ms, ui.last_scene_ms,
                ui.last_draw_ms, s.result() ? 1000.0 * s.result()->wall_s : 0.0);
    ImGui::NextColumn();
    ImGui::BeginChild("log", ImVec2(0, 0), true);
    const auto& log = s.log();
    const size_t first = log.size() > 200 ? log.size() - 200 : 0;
    for (size_t i = first; i < log.size(); ++i) {
        const LogLine& l = log[i];
        const ImU32 c = l.level == LogLine::Level::Error     ? IM_COL32(255, 90, 80, 255)
                        : l.level == LogLine::Level::Warning ? IM_COL32(240, 200, 90, 255)
                                                             : IM_COL32(200, 200, 200, 255);
        ImGui::PushStyleColor(ImGuiCol_Text, c);
        ImGui::TextWrapped("%s", l.text.c_str());
        ImGui::PopStyleColor();
    }
    if (ImGui::GetScrollY() >= ImGui::GetScrollMaxY() - 20) ImGui::SetScrollHereY(1.0f);
    ImGui::EndChild();
    ImGui::Columns(1);
}

}  // namespace traverse::editor
