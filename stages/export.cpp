// percola-export: one frame of a percola particle file for another viewer, as a
// LAMMPS/LIGGGHTS text dump (OVITO; percola-prepare --from-liggghts-dump reads it back) or
// legacy VTK (ParaView, VisIt). docs/model.md, "Stages and files". Read, format, write.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "io/atomic_file.hpp"
#include "io/export.hpp"
#include "io/json.hpp"
#include "stage/driver.hpp"

int main(int argc, char** argv) {
  using namespace percola;
  CLI::App app{
      "percola-export: the particles of a percola HDF5 file (the output or checkpoint of prepare, "
      "equilibrate or shear; a tracer run's fines included, as kind 3) as a LAMMPS/LIGGGHTS text dump "
      "(OVITO opens it; percola-prepare --from-liggghts-dump --no-settle reads it back unchanged) or as "
      "legacy VTK (an unstructured grid of vertices) (ParaView). One frame, the file's state, or with "
      "--trajectory every frame of a shear run's /trajectory."};
  app.set_help_flag("--help", "Print this help and exit");
  stage::Stage stg("export", app);
  std::string in, out, format = "lammps-dump";
  bool quiet = false, trajectory = false;
  app.add_option("--in", in, "percola HDF5 file with /particles")->required();
  app.add_option("--out", out, "output file: .dump for lammps-dump, .vtk for vtk; written only when complete")->required();
  app.add_option("--format", format, "lammps-dump (ITEM: ATOMS id type radius mass x y z vx vy vz omegax omegay "
                 "omegaz; type = kind + 1) or vtk (legacy, ASCII)")
      ->check(CLI::IsMember({"lammps-dump", "vtk"}))->capture_default_str();
  app.add_flag("--trajectory", trajectory, "every frame of a shear run's /trajectory (percola-shear --trajectory-every), "
               "positions only (id type radius x y z): one dump of all frames (OVITO plays it), or for vtk one file per "
               "frame, OUT's name with _NNNNNN (the frame) before .vtk (ParaView opens the series)");
  app.add_flag("--quiet", quiet, "accepted for symmetry with the other stages (export prints only its summary)");
  app.set_config("--config", "", "CLI11 config file (TOML/INI) with these options; the command line wins");
  if (const auto rc = stg.parse(argc, argv)) return *rc;
  return stg.run([&] {
    const bool dump = format == "lammps-dump";
    stg.claim_output(out, {in}, dump ? ".dump" : ".vtk");
    if (!trajectory) {
      const auto frame = io::read_particle_frame(in);
      io::write_file_atomically(out, dump ? io::lammps_dump(frame)
                                          : io::legacy_vtk(frame, "percola particles of " + in));
      std::cout << "{\"stage\":\"export\",\"format\":" << io::json_string(format) << ",\"n_particles\":"
                << frame.size() << ",\"time\":" << io::json_number(frame.time, 17) << ",\"out\":"
                << io::json_string(out) << "}" << std::endl;
      return;
    }
    const auto frames = io::read_trajectory_frames(in);
    std::string text, first;
    for (std::size_t q = 0; q < frames.size(); ++q) {
      if (dump) {
        text += io::lammps_dump(frames[q]);
        continue;
      }
      char suffix[32];
      std::snprintf(suffix, sizeof suffix, "_%06zu.vtk", q);
      const std::string path = out.substr(0, out.size() - 4) + suffix;
      if (q == 0) first = path;
      io::write_file_atomically(path, io::legacy_vtk(frames[q], "percola trajectory frame " + std::to_string(q) +
                                                              ", t = " + stage::number(frames[q].time) + " s, of " + in));
    }
    if (dump) io::write_file_atomically(out, text);
    std::cout << "{\"stage\":\"export\",\"format\":" << io::json_string(format) << ",\"frames\":" << frames.size()
              << ",\"n_particles\":" << (frames.empty() ? 0 : frames[0].size()) << ",\"out\":"
              << io::json_string(dump ? out : first) << "}" << std::endl;
  });
}
