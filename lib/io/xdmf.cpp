#include "io/xdmf.hpp"

#include <filesystem>
#include <sstream>

#include "io/format.hpp"
#include "io/hdf5_file.hpp"

namespace percola::io {

std::string xdmf_path(const std::string& h5_path) {
  const std::string ext = ".h5";
  if (h5_path.size() > ext.size() && h5_path.compare(h5_path.size() - ext.size(), ext.size(), ext) == 0)
    return h5_path.substr(0, h5_path.size() - ext.size()) + ".xdmf";
  return h5_path + ".xdmf";
}

namespace {

// XML-escaped text for an attribute value.
std::string escaped(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

std::string fines_xdmf_path(const std::string& h5_path) {
  const std::string p = xdmf_path(h5_path);
  return p.substr(0, p.size() - 5) + ".fines.xdmf";
}

std::string trajectory_xdmf_path(const std::string& h5_path) {
  const std::string p = xdmf_path(h5_path);
  return p.substr(0, p.size() - 5) + ".trajectory.xdmf";
}

std::vector<std::string> sidecar_paths(const std::string& h5_path) {
  return {xdmf_path(h5_path), fines_xdmf_path(h5_path), trajectory_xdmf_path(h5_path)};
}

namespace {

// The points of `group` (its position, radius, kind, id, velocity and angular_velocity,
// those that exist) as one XDMF grid.
std::string points_text(const h5::File& f, const std::string& group, const std::string& what) {
  const std::string& h5_path = f.path();
  const auto shape = f.shape(group + "/position");
  const std::size_t n = shape.empty() ? 0 : shape[0];
  // The datasets are named relative to the sidecar, which sits beside the file.
  const std::string h5 = escaped(std::filesystem::path(h5_path).filename().string());
  auto data = [&](const std::string& dims, const char* type, int precision, const std::string& name) {
    return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type + "\" Precision=\"" +
           std::to_string(precision) + "\" Format=\"HDF\">" + h5 + ":" + name + "</DataItem>";
  };
  const std::string N = std::to_string(n), N3 = N + " 3";
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<!-- percola: " << what << " of " << h5
    << " as points (ParaView: open this file, then Point Gaussian with its scale array radius). "
       "kind: 0 bed, 1 bottom wall, 2 top wall, 3 fine. SI units. -->\n";
  // The box and the clock in a comment: XDMF readers differ on Information and Time
  // elements (meshio refuses both in a single grid).
  if (f.has_attr("/box", "Lx"))
    x << "<!-- box: x in [0, " << exact(f.attr_double("/box", "Lx")) << ") and z in [0, "
      << exact(f.attr_double("/box", "Lz")) << ") periodic; bottom plane y = "
      << exact(f.attr_double("/box", "y_bottom")) << " m, top plane y = " << exact(f.attr_double("/box", "y_top"))
      << " m -->\n";
  if (f.has_attr("/clock", "time")) x << "<!-- simulated time: " << exact(f.attr_double("/clock", "time")) << " s -->\n";
  x
    << "<Xdmf Version=\"3.0\">\n <Domain>\n  <Grid Name=\"" << group.substr(1) << "\" GridType=\"Uniform\">\n";
  // Polyvertex: one point per element; the connectivity 0 .. N-1 is written inline (it is
  // no dataset of the file), which readers such as meshio need.
  x << "   <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << N << "\" NodesPerElement=\"1\">\n"
    << "    <DataItem Dimensions=\"" << N << "\" NumberType=\"Int\" Precision=\"8\" Format=\"XML\">";
  for (std::size_t i = 0; i < n; ++i) x << (i ? " " : "") << i;
  x << "</DataItem>\n   </Topology>\n"
    << "   <Geometry GeometryType=\"XYZ\">\n    " << data(N3, "Float", 8, group + "/position")
    << "\n   </Geometry>\n";
  auto attribute = [&](const char* name, const char* kind, const std::string& dims, const char* type,
                       int precision, const std::string& dataset) {
    if (!f.exists(dataset)) return;
    x << "   <Attribute Name=\"" << name << "\" AttributeType=\"" << kind << "\" Center=\"Node\">\n    "
      << data(dims, type, precision, dataset) << "\n   </Attribute>\n";
  };
  attribute("radius", "Scalar", N, "Float", 8, group + "/radius");
  attribute("kind", "Scalar", N, "Int", 4, group + "/kind");
  attribute("id", "Scalar", N, "UInt", 8, group + "/id");
  attribute("velocity", "Vector", N3, "Float", 8, group + "/velocity");
  attribute("angular_velocity", "Vector", N3, "Float", 8, group + "/angular_velocity");
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  return x.str();
}

// /trajectory as one temporal collection per kind of point (the fines; the bed and walls
// where recorded): each frame a grid whose geometry is a hyperslab of the frames' positions.
// The topology (Polyvertex, one point per element) needs no connectivity.
std::string trajectory_text(const h5::File& f) {
  const std::string h5 = escaped(std::filesystem::path(f.path()).filename().string());
  const auto time = f.read_doubles("/trajectory/time");
  const std::size_t F = time.size();
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<!-- percola: the trajectory of " << h5
    << " (/trajectory), one grid per frame, XDMF 2 (ParaView: open this file with its \"XDMF Reader\", press "
       "play; Point Gaussian with its scale array radius shows the spheres; the Xdmf3 readers do not read its "
       "hyperslabs). pass: the index into /passes of each fine's pass. SI units. -->\n"
    << "<Xdmf Version=\"2.0\">\n <Domain>\n";
  auto collection = [&](const std::string& name, const std::string& positions,
                        const std::vector<std::pair<std::string, std::string>>& fixed, const std::string& pass) {
    const auto shape = f.shape(positions);
    const std::string N = std::to_string(shape.size() > 1 ? shape[1] : 0);
    const std::string all = std::to_string(F) + " " + N;
    x << "  <Grid Name=\"" << name << "\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (std::size_t q = 0; q < F; ++q) {
      const std::string fr = std::to_string(q);
      auto slab = [&](const std::string& dataset, const std::string& row, int rank) {
        const std::string start = rank == 3 ? fr + " 0 0" : fr + " 0", stride = rank == 3 ? "1 1 1" : "1 1";
        const std::string count = rank == 3 ? "1 " + N + " 3" : "1 " + N;
        const std::string number = rank == 3 ? "Float" : "Int";
        return "<DataItem ItemType=\"HyperSlab\" Dimensions=\"" + row + "\" NumberType=\"" + number +
               "\" Precision=\"8\"><DataItem Dimensions=\"3 " +
               std::to_string(rank) + "\" Format=\"XML\">" + start + " " + stride + " " + count +
               "</DataItem><DataItem Dimensions=\"" + all + (rank == 3 ? " 3" : "") + "\" NumberType=\"" + number +
               "\" Precision=\"8\" Format=\"HDF\">" + h5 + ":" + dataset +
               "</DataItem></DataItem>";
      };
      x << "   <Grid Name=\"" << name << " " << fr << "\" GridType=\"Uniform\"><Time Value=\"" << exact(time[q])
        << "\"/><Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << N
        << "\" NodesPerElement=\"1\"/><Geometry GeometryType=\"XYZ\">" << slab(positions, N + " 3", 3) << "</Geometry>";
      for (const auto& [attr, dataset] : fixed)
        x << "<Attribute Name=\"" << attr << "\" AttributeType=\"Scalar\" Center=\"Node\"><DataItem Dimensions=\"" << N
          << "\" NumberType=\"" << (attr == "kind" ? "Int\" Precision=\"4" : "Float\" Precision=\"8") << "\" Format=\"HDF\">"
          << h5 << ":" << dataset << "</DataItem></Attribute>";
      if (!pass.empty())
        x << "<Attribute Name=\"pass\" AttributeType=\"Scalar\" Center=\"Node\">" << slab(pass, N, 2) << "</Attribute>";
      x << "</Grid>\n";
    }
    x << "  </Grid>\n";
  };
  collection("fines", "/trajectory/fine_position", {{"radius", "/trajectory/fine_radius"}}, "/trajectory/fine_pass");
  if (f.exists("/trajectory/bed_position"))
    collection("bed", "/trajectory/bed_position", {{"radius", "/trajectory/bed_radius"}, {"kind", "/trajectory/bed_kind"}}, "");
  x << " </Domain>\n</Xdmf>\n";
  return x.str();
}

}  // namespace

std::vector<std::pair<std::string, std::string>> xdmf_sidecars(const h5::File& f) {
  std::vector<std::pair<std::string, std::string>> out;
  if (!f.exists("/particles/position")) return out;
  out.emplace_back(xdmf_path(f.path()), points_text(f, "/particles", "the particles"));
  // The tracer's fines are no particles of the bed's system: a second sidecar.
  if (f.exists("/tracer/position"))
    out.emplace_back(fines_xdmf_path(f.path()), points_text(f, "/tracer", "the tracer fines"));
  if (f.exists("/trajectory/time")) out.emplace_back(trajectory_xdmf_path(f.path()), trajectory_text(f));
  return out;
}

}  // namespace percola::io
