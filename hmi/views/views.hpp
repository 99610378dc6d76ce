// One Draw function per panel, each in its own file. A panel draws into the rectangle it is
// given, reads the model, and turns touches into the model's requests.
#pragma once

#include <imgui.h>

#include "app/model.hpp"
#include "view_context.hpp"

namespace boomdamp::hmi {

struct Rect {
  ImVec2 pos;
  ImVec2 size;
};

// Operator screen.
void DrawHeader(AppModel& model, ViewContext& ctx, Rect r);             // header_view.cpp
void DrawForcePanel(AppModel& model, ViewContext& ctx, Rect r);         // force_view.cpp
void DrawPistonPanel(AppModel& model, ViewContext& ctx, Rect r);        // piston_view.cpp
void DrawKpiPanel(AppModel& model, ViewContext& ctx, Rect r);           // kpi_view.cpp
void DrawDampingToggle(AppModel& model, ViewContext& ctx, Rect r);      // damping_toggle_view.cpp
void DrawSpringDamperPanel(AppModel& model, ViewContext& ctx, Rect r);  // spring_damper_view.cpp
void DrawJogPanel(AppModel& model, ViewContext& ctx, Rect r);           // jog_view.cpp
void DrawAlarmsPanel(AppModel& model, ViewContext& ctx, Rect r);        // alarms_view.cpp

// Technician screen.
void DrawLimitsPanel(AppModel& model, ViewContext& ctx, Rect r);       // limits_view.cpp
void DrawSettingsPanel(AppModel& model, ViewContext& ctx, Rect r);     // settings_view.cpp
void DrawTuningPanel(AppModel& model, ViewContext& ctx, Rect r);       // tuning_view.cpp
void DrawSessionsPanel(AppModel& model, ViewContext& ctx, Rect r);     // sessions_view.cpp
void DrawSessionPlotPanel(AppModel& model, ViewContext& ctx, Rect r);  // session_plot_view.cpp
// The pose schedule and where the boom is in it; with_close: a SESSIONS button back to the
// sessions (the large screen, where the schedule takes their place).
void DrawSchedulePanel(AppModel& model, ViewContext& ctx, Rect r,
                       bool with_close);  // schedule_view

// A session's force over time with its damping episodes shaded, in [t0_s, t1_s] of session time
// (session_plot_view.cpp; the report uses it too).
// Only samples in [data_t0_s, data_t1_s] are drawn (an episode on an axis longer than it).
void DrawSessionForce(const ViewContext& ctx, const SessionData& session, ImVec2 p0, ImVec2 p1,
                      double t0_s, double t1_s, double y_lo_kN, double y_hi_kN, bool shade_episodes,
                      double t_ref_s, double data_t0_s = -1e300, double data_t1_s = 1e300);

// The whole frame: header and the screen the model selects (screen_view.cpp).
void DrawScreen(AppModel& model, ViewContext& ctx, ImVec2 display_size);

// `boomdamp-hmi report`: a session's damping off and on episodes side by side with their KPIs
// (report_view.cpp).
void DrawReport(const SessionData& session, ViewContext& ctx, ImVec2 display_size);

// `boomdamp-hmi report --envelope FILE`: the pumping envelope's heatmap (envelope_view.cpp).
struct EnvelopeData;
void DrawEnvelopeReport(const EnvelopeData& envelope, ViewContext& ctx, ImVec2 display_size);

// `boomdamp-hmi report --commissioning`: a session's valve curve and ringdown, measured against
// what the analysis made of them (commissioning_report_view.cpp).
struct CommissioningData;
void DrawCommissioningReport(const CommissioningData& c, ViewContext& ctx, ImVec2 display_size);

}  // namespace boomdamp::hmi
