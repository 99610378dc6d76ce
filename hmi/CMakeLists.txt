# boomdamp-hmi: app/ (state model and IPC client, no ImGui), views/ (one Draw function per
# panel), backend/ (GLFW window or EGL off-screen), main/ (frame loop, CLI). Everything from
# Debian: libimgui-dev (with its GLFW and OpenGL3 backends), libglfw3-dev, GLVND's libOpenGL and
# libEGL, libstb-dev, libsqlite3-dev, fonts-dejavu-core.
find_package(PkgConfig REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(glfw3 3.3 REQUIRED)
find_package(SQLite3 REQUIRED)

set(BOOMDAMP_HMI_FONT_DIR /usr/share/fonts/truetype/dejavu CACHE PATH
    "Where DejaVuSans.ttf and DejaVuSans-Bold.ttf are (Debian: fonts-dejavu-core)")

# The app state may not see ImGui: it gets no ImGui include path at all.
add_library(boomdamp_hmi_app STATIC
  app/model.cpp
  app/session_data.cpp
  app/tune.cpp
  app/scenes.cpp
  app/script.cpp
  app/ipc_client.cpp
  app/session_store.cpp
  app/envelope_data.cpp
  app/commissioning_data.cpp)
target_include_directories(boomdamp_hmi_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boomdamp_hmi_app PUBLIC boomdamp_ipc nlohmann_json::nlohmann_json
                      Threads::Threads PRIVATE SQLite::SQLite3)

add_library(boomdamp_hmi_views STATIC
  views/theme.cpp
  views/widgets.cpp
  views/screen_view.cpp
  views/header_view.cpp
  views/force_view.cpp
  views/piston_view.cpp
  views/kpi_view.cpp
  views/damping_toggle_view.cpp
  views/spring_damper_view.cpp
  views/jog_view.cpp
  views/alarms_view.cpp
  views/limits_view.cpp
  views/settings_view.cpp
  views/tuning_view.cpp
  views/sessions_view.cpp
  views/session_plot_view.cpp
  views/schedule_view.cpp
  views/report_view.cpp
  views/envelope_view.cpp
  views/commissioning_report_view.cpp)
# boomdamp_shared for the envelope colour scale the simulator draws with too.
target_link_libraries(boomdamp_hmi_views PUBLIC boomdamp_hmi_app PkgConfig::IMGUI PRIVATE boomdamp_shared)

add_library(boomdamp_hmi_backend STATIC
  backend/gl.cpp
  backend/egl_backend.cpp
  backend/glfw_backend.cpp
  backend/image_io.cpp)
target_include_directories(boomdamp_hmi_backend PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boomdamp_hmi_backend PUBLIC PkgConfig::IMGUI PkgConfig::STB
                      PRIVATE OpenGL::OpenGL OpenGL::EGL glfw ${CMAKE_DL_LIBS})

# The frame loop, shared by the binary and the benchmark.
add_library(boomdamp_hmi_ui STATIC main/ui.cpp main/script_runner.cpp)
target_link_libraries(boomdamp_hmi_ui PUBLIC boomdamp_hmi_views boomdamp_hmi_backend)

add_executable(boomdamp-hmi main/main.cpp)
target_link_libraries(boomdamp-hmi PRIVATE boomdamp_hmi_ui CLI11::CLI11)
target_compile_definitions(boomdamp-hmi PRIVATE
  BOOMDAMP_FONT_DIR="${BOOMDAMP_HMI_FONT_DIR}" BOOMDAMP_VERSION="${PROJECT_VERSION}")

# Frame cost off-screen: the HMI's frame against a bare ImGui frame of the same size.
add_executable(boomdamp-hmi-bench bench/frame_bench.cpp)
target_link_libraries(boomdamp-hmi-bench PRIVATE boomdamp_hmi_ui)
target_compile_definitions(boomdamp-hmi-bench PRIVATE BOOMDAMP_FONT_DIR="${BOOMDAMP_HMI_FONT_DIR}")
