// The sequence: the command list with its parameters editable in place,
// add / insert / delete / reorder, and the .seq text beside it. An edit in
// either is one action on the session, so the other shows it at once.
#include "app/editor/gui.hpp"

#include "sequence/parser.hpp"

#include <imgui.h>
#include <imgui_stdlib.h>

namespace traverse::editor {

namespace {

Action edit(int index, const std::string& key, double value) {
    Action a;
    a.kind = Action::Kind::Edit;
    a.index = index;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", value);
    a.params = {{key, buf}};
    a.merge_key = "edit " + std::to_string(index) + " " + key;
    return a;
}

}  // namespace

void draw_sequence_panel(EditorGui& gui, Session& s) {
    GuiState& ui = gui.state();
    if (!s.has_world()) return;
    const std::vector<Command>& cmds = s.commands();
    ImGui::Text("Sequence: %zu commands", cmds.size());
    ImGui::SameLine();
    if (ImGui::SmallButton("+ARC")) {
        Action a;
        a.kind = s.selected() > 0 ? Action::Kind::Insert : Action::Kind::Append;
        a.index = s.selected() + 1;
        a.command = arc_command(1.0);
        if (a.kind == Action::Kind::Insert && a.index > int(cmds.size())) a.kind = Action::Kind::Append;
        gui.act(s, a);
    }
    ImGui::SameLine();
    if (ImGui::SmallButton("+TURN")) {
        Action a;
        a.kind = s.selected() > 0 && s.selected() < int(cmds.size()) ? Action::Kind::Insert : Action::Kind::Append;
        a.index = s.selected() + 1;
        a.command = turn_command(30.0, false);
        gui.act(s, a);
    }
    ImGui::SameLine();
    ImGui::BeginDisabled(s.undo_depth() == 0);
    if (ImGui::SmallButton("Undo")) {
        Action a;
        a.kind = Action::Kind::Undo;
        gui.act(s, a);
    }
    ImGui::EndDisabled();
    ImGui::SameLine();
    ImGui::BeginDisabled(s.redo_depth() == 0);
    if (ImGui::SmallButton("Redo")) {
        Action a;
        a.kind = Action::Kind::Redo;
        gui.act(s, a);
    }
    ImGui::EndDisabled();

    const float list_h = ImGui::GetContentRegionAvail().y * 0.55f;
    if (ImGui::BeginTable("commands", 4, ImGuiTableFlags_RowBg | ImGuiTableFlags_ScrollY | ImGuiTableFlags_BordersInnerH,
                          ImVec2(0, list_h))) {
        ImGui::TableSetupColumn("#", ImGuiTableColumnFlags_WidthFixed, 24);
        ImGui::TableSetupColumn("command", ImGuiTableColumnFlags_WidthFixed, 44);
        ImGui::TableSetupColumn("parameters", ImGuiTableColumnFlags_WidthStretch);
        ImGui::TableSetupColumn("", ImGuiTableColumnFlags_WidthFixed, 62);
        const Rehearsal* r = s.current();
        for (int i = 0; i < int(cmds.size()); ++i) {
            const Command c = cmds[i];  // a copy: an action below may change the list
            ImGui::PushID(i);
            ImGui::TableNextRow();
            ImGui::TableNextColumn();
            // A command the drive stopped in, or never reached, reads red.
            const bool reached = !r || i < int(r->command_first_sample.size());
            bool flagged = false;
            if (r)
                for (const Event& e : r->events)
                    if (e.command == i && (e.kind == Event::Kind::Stop || e.kind == Event::Kind::Violation)) flagged = true;
            if (flagged || !reached) ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(255, 90, 80, 255));
            char label[16];
            std::snprintf(label, sizeof label, "%d", i + 1);
            if (ImGui::Selectable(label, s.selected() == i + 1, ImGuiSelectableFlags_SpanAllColumns | ImGuiSelectableFlags_AllowItemOverlap)) {
                Action a;
                a.kind = Action::Kind::Select;
                a.index = s.selected() == i + 1 ? 0 : i + 1;
                gui.act(s, a);
            }
            if (flagged || !reached) ImGui::PopStyleColor();
            ImGui::TableNextColumn();
            ImGui::TextUnformatted(c.kind == Command::Kind::Arc ? "ARC" : "TURN");
            ImGui::TableNextColumn();
            ImGui::PushItemWidth((ImGui::GetContentRegionAvail().x - 8) * (c.kind == Command::Kind::Arc ? 0.5f : 1.0f));
            if (c.kind == Command::Kind::Arc) {
                double len = c.length_m;
                if (ImGui::InputDouble("##len", &len, 0.0, 0.0, "L %.2f m", ImGuiInputTextFlags_EnterReturnsTrue) ||
                    (ImGui::IsItemDeactivatedAfterEdit() && len != c.length_m))
                    gui.act(s, edit(i + 1, "length", len));
                ImGui::SameLine();
                double rad = std::isfinite(c.radius_m) ? c.radius_m : 0.0;
                if (ImGui::InputDouble("##rad", &rad, 0.0, 0.0, std::isfinite(c.radius_m) ? "R %.2f m" : "straight",
                                       ImGuiInputTextFlags_EnterReturnsTrue) ||
                    (ImGui::IsItemDeactivatedAfterEdit() && rad != (std::isfinite(c.radius_m) ? c.radius_m : 0.0))) {
                    if (rad == 0.0) {
                        Action a = edit(i + 1, "radius", 0);
                        a.params = {{"radius", "straight"}};
                        gui.act(s, a);
                    } else {
                        gui.act(s, edit(i + 1, "radius", rad));
                    }
                }
            } else {
                double deg = rad_to_deg(c.turn_rad);
                const char* fmt = c.turn_absolute ? "heading %.1f deg" : "by %.1f deg";
                if (ImGui::InputDouble("##deg", &deg, 0.0, 0.0, fmt, ImGuiInputTextFlags_EnterReturnsTrue) ||
                    (ImGui::IsItemDeactivatedAfterEdit() && deg != rad_to_deg(c.turn_rad)))
                    gui.act(s, edit(i + 1, c.turn_absolute ? "heading" : "by", deg));
            }
            ImGui::PopItemWidth();
            ImGui::TableNextColumn();
            auto button = [&](const char* text, Action::Kind k, int to) {
                if (ImGui::SmallButton(text)) {
                    Action a;
                    a.kind = k;
                    a.index = i + 1;
                    a.index2 = to;
                    gui.act(s, a);
                }
            };
            ImGui::BeginDisabled(i == 0);
            button("^", Action::Kind::Move, i);
            ImGui::EndDisabled();
            ImGui::SameLine();
            ImGui::BeginDisabled(i + 1 == int(cmds.size()));
            button("v", Action::Kind::Move, i + 2);
            ImGui::EndDisabled();
            ImGui::SameLine();
            button("x", Action::Kind::Delete, 0);
            ImGui::PopID();
        }
        ImGui::EndTable();
    }

    // The .seq text: typed text that parses replaces the sequence at once (one
    // undo step per typing burst); text that does not parse shows its error and
    // leaves the sequence as it was.
    ImGui::TextUnformatted(".seq text");
    // While the driver types, the text is theirs; otherwise it follows the session.
    if (ui.seq_buffer_generation != s.generation() && !ui.seq_typing) {
        ui.seq_buffer = s.sequence_text();
        ui.seq_error.clear();
        ui.seq_buffer_generation = s.generation();
    }
    const float text_h = ImGui::GetContentRegionAvail().y - (ui.seq_error.empty() ? 4 : 40);
    if (ImGui::InputTextMultiline("##seq", &ui.seq_buffer, ImVec2(-1, std::max(40.0f, text_h)))) {
        Loaded<Sequence> p = parse_sequence(ui.seq_buffer, "text");
        const bool blank = ui.seq_buffer.find_first_not_of(" \t\r\n") == std::string::npos;
        if (p.ok() || blank) {
            ui.seq_error.clear();
            if (blank ? !s.commands().empty() : ui.seq_buffer != s.sequence_text()) {  // comments typed are kept too
                Action a;
                a.kind = Action::Kind::Text;
                a.text = ui.seq_buffer;
                a.merge_key = "typing";
                gui.act(s, a);
                ui.seq_buffer_generation = s.generation();
            }
        } else {
            ui.seq_error = p.errors.empty() ? "does not parse" : format(p.errors.front());
        }
    }
    ui.seq_typing = ImGui::IsItemActive();
    if (!ui.seq_error.empty()) {
        ImGui::PushStyleColor(ImGuiCol_Text, IM_COL32(255, 90, 80, 255));
        ImGui::TextWrapped("%s", ui.seq_error.c_str());
        ImGui::PopStyleColor();
    }
}

}  // namespace traverse::editor
