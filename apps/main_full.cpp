// treekit-full: every treekit command. `treekit` runs the light ones itself and hands the
// rest here (app.h).

#include "app.h"
#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app;
  treekit::cli::configure_root(app);
  treekit::cli::add_light_commands(app, treekit::cli::exact_tube_search());
  treekit::cli::add_check_command(app);
  treekit::cli::add_fillet_command(app);
  treekit::cli::add_render_command(app);
  treekit::cli::add_lod_command(app);
  treekit::cli::add_bind_command(app);
  treekit::cli::add_deform_command(app);
  return treekit::cli::run(app, argc, argv);
}
