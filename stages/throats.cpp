// percola-throats: the pore throats (constriction diameters) of a bed checkpoint and
// the passing fraction P_p(R) they imply (docs/model.md, "Pore throats"). Read,
// triangulate, write.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"
#include "io/json.hpp"
#include "stage/driver.hpp"
#include "throats/bed.hpp"
#include "throats/statistics.hpp"
#include "throats/triangulation.hpp"

namespace {

using namespace percola;
using namespace percola::throats;

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

double parse_size_ratio(const std::string& text) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value) || value <= 0)
    throw Error("--R: '" + text + "' is not a positive number");
  if (value < 1 || value > 1000) throw Error("--R: " + text + " is not a size ratio d/d_f from 1 to 1000");
  return value;
}

// A stream that discards what it is given (--quiet).
std::ostream& null_stream() {
  static std::ostream sink(nullptr);
  return sink;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "percola-throats: constriction (pore-throat) diameters of the bed in a percola "
      "checkpoint, from the Delaunay (or regular) triangulation of the bed-particle "
      "centres, periodic in x and z, inside the measurement band; and P_p(R), the fraction "
      "of throats wider than a fine of diameter d / R."};
  app.set_help_flag("--help", "Print this help and exit");
  stage::Stage stg("throats", app);
  std::string in, out;
  std::vector<std::string> ratio_lists = {"2,3,4,5,6,6.5,7"};
  bool regular = false;
  std::string constriction_text = "tangent";
  double band_low = 0.2, band_high = 0.8, histogram_top = 0;
  int bins = 50, threads = 1;
  app.add_option("--in", in, "Checkpoint to analyse (HDF5; any percola stage output)")->required();
  app.add_option("--out", out, "Output file (HDF5); written only when complete")->required();
  // Each argument (or config-file array item) split here: an empty item (--R 2,,3 or
  // --R ,) is an error, not dropped.
  app.add_option("--R", ratio_lists,
                 "Size ratios R = d / d_f (dimensionless) at which to report P_p, comma separated")
      ->capture_default_str();
  app.add_flag("--regular", regular,
               "Use the regular triangulation weighted by radius^2 (m^2) instead of plain Delaunay");
  app.add_option("--constriction", constriction_text,
                 "Constriction of a facet: 'tangent', the circle in the plane of the three centres "
                 "externally tangent to the three sphere sections wherever its centre falls (the "
                 "literature's), or 'in-facet', the largest disc centred inside the triangle; "
                 "both are written, P_p and the thresholds follow this one")
      ->check(CLI::IsMember({"tangent", "in-facet"}))
      ->capture_default_str();
  app.add_option("--band-low", band_low,
                 "Bottom of the measurement band, as a fraction of the gap h between the wall "
                 "planes above the bottom plane (dimensionless)")
      ->capture_default_str()
      ->check(stage::between(0, 1));
  app.add_option("--band-high", band_high,
                 "Top of the measurement band, fraction of h above the bottom plane (dimensionless)")
      ->capture_default_str()
      ->check(stage::between(0, 1));
  app.add_option("--bins", bins, "Histogram bins of diameter / d, 1 to 100000")
      ->check(stage::between(1, 100000))
      ->capture_default_str();
  app.add_option("--hist-max", histogram_top,
                 "Top histogram edge in units of d (dimensionless; 0: the largest diameter)")
      ->capture_default_str()
      ->check(stage::non_negative(1e3));
  app.add_option("--threads", threads, "Worker threads (accepted; the triangulation is sequential)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress lines on stderr");
  app.set_config("--config", "", "CLI11 config file (TOML/INI) with these options; the command line wins");

  if (const auto rc = stg.parse(argc, argv)) return *rc;

  return stg.run([&] {
    stg.claim_output(out, {in});
    // The R list, with each R's text kept as given: it names the JSON keys and attributes.
    std::vector<std::string> ratio_keys;
    std::vector<double> ratios;
    std::vector<std::string> ratio_text;
    for (const auto& list : ratio_lists)
      for (std::size_t start = 0;;) {
        const auto comma = list.find(',', start);
        ratio_text.push_back(list.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
    for (const auto& t : ratio_text) {
      const std::string key = trim(t);
      if (key.empty()) throw Error("--R: an empty size ratio in the list (write e.g. --R 2,3,6.5)");
      if (std::find(ratio_keys.begin(), ratio_keys.end(), key) != ratio_keys.end())
        throw Error("--R: " + key + " given twice");
      ratio_keys.push_back(key);
      ratios.push_back(parse_size_ratio(key));
    }
    if (ratios.empty()) throw Error("--R: no size ratio given");
    if (!(band_low >= 0 && band_low < band_high && band_high <= 1))
      throw Error("--band-low, --band-high: need 0 <= low < high <= 1 (fractions of h)");

    const Bed bed = read_bed(in);
    ThroatOptions options;
    options.triangulation = regular ? TriangulationKind::regular : TriangulationKind::delaunay;
    options.band_low = band_low;
    options.band_high = band_high;
    options.constriction = constriction_definition_from_string(constriction_text);
    const ConstrictionDefinition other = options.constriction == ConstrictionDefinition::tangent
                                             ? ConstrictionDefinition::in_facet
                                             : ConstrictionDefinition::tangent;
    std::ostream& info = quiet ? null_stream() : std::cerr;
    info << "percola-throats: " << in << ": " << bed.size() << " particles, d = " << bed.d
              << " m; " << to_string(options.triangulation) << " triangulation, band "
              << band_low << " h .. " << band_high << " h; " << to_string(options.constriction)
              << " constriction\n";

    const FacetCensus census = band_facets(bed, options);
    info << "percola-throats: " << census.facets.size() << " facets in the band from "
              << census.n_bed << " bed and " << census.n_wall << " wall particles ("
              << census.n_vertices << " vertices with images); left out: "
              << census.n_rejected_wall << " next to walls, " << census.n_rejected_hull
              << " on the hull\n";
    const double n_counted = static_cast<double>(std::max<std::size_t>(census.facets.size(), 1));
    const double fraction_centre_outside = static_cast<double>(census.n_centre_outside) / n_counted;
    info << "percola-throats: tangent circle centred outside its triangle on "
              << census.n_centre_outside << " facets (" << fraction_centre_outside
              << "); tangent fell back to in-facet on " << census.n_tangent_fallback << "\n";

    std::vector<double> diameter, diameter_over_d, centroid, diameter_tangent, diameter_in_facet;
    std::vector<double> diameter_other;  // of the other definition
    std::vector<std::int32_t> tangent_status;
    std::vector<std::uint64_t> facet_ids;
    for (const auto& f : census.facets) {
      diameter.push_back(f.diameter);
      diameter_tangent.push_back(f.diameter_tangent);
      diameter_in_facet.push_back(f.diameter_in_facet);
      diameter_other.push_back(other == ConstrictionDefinition::tangent ? f.diameter_tangent
                                                                        : f.diameter_in_facet);
      tangent_status.push_back(f.tangent_fallback ? 2 : f.tangent_centre_outside ? 1 : 0);
      diameter_over_d.push_back(f.diameter / bed.d);
      centroid.insert(centroid.end(), f.centroid.begin(), f.centroid.end());
      for (auto p : f.particle) facet_ids.push_back(bed.id.empty() ? p : bed.id[p]);
    }
    const ThroatStatistics stats = throat_statistics(diameter, bed.d, ratios, bins, histogram_top);
    const ThroatStatistics other_stats =
        throat_statistics(diameter_other, bed.d, ratios, bins, histogram_top);
    const ThroatStatistics& tangent_stats =
        other == ConstrictionDefinition::tangent ? other_stats : stats;
    const ThroatStatistics& in_facet_stats =
        other == ConstrictionDefinition::in_facet ? other_stats : stats;

    auto file = h5::File::create(out);
    stg.write_provenance(file, "throats");
    // One row per counted facet, ordered by the facets' particle indices.
    file.write("/constrictions/diameter", diameter, "m");
    file.write("/constrictions/diameter_over_d", diameter_over_d, "1");
    file.set_attr("/constrictions/diameter", "definition", to_string(options.constriction));
    file.write("/constrictions/diameter_tangent", diameter_tangent, "m");
    file.write("/constrictions/diameter_in_facet", diameter_in_facet, "m");
    // 0: tangent centre inside the triangle, 1: outside, 2: tangent fell back to in-facet.
    file.write("/constrictions/tangent_status", tangent_status, "1");
    file.write("/constrictions/particle_id", facet_ids, "1", {census.facets.size(), 3});
    file.write("/constrictions/centroid", centroid, "m", {census.facets.size(), 3});
    file.write("/histogram/edges_over_d", stats.histogram_edges_over_d, "1");
    file.write("/histogram/counts", stats.histogram_counts, "1");
    file.write("/P_p/R", stats.R, "1");
    file.write("/P_p/value", stats.P_p, "1");

    const std::string kind = to_string(options.triangulation);
    auto per_ratio = [&](const ThroatStatistics& st) {
      stage::Summary::Numbers v;
      for (std::size_t i = 0; i < ratios.size(); ++i) v.emplace_back(ratio_keys[i], st.P_p[i]);
      return v;
    };
    // Written once, to /summary and as the JSON line; P_p_<R> follows the chosen
    // constriction, and both definitions come from the same facets.
    stage::Summary sum;
    sum.add("n_facets", std::int64_t(stats.n_facets())).add("d", bed.d, "m");
    sum.add("R_at_P_p_0.5", stats.R_at_P_p_50).add("R_at_P_p_0.9", stats.R_at_P_p_90);
    sum.add("R_at_P_p_0.99", stats.R_at_P_p_99).add("R_t", stats.R_t);
    sum.add("R_t_description",
            "R_t: d / the smallest open constriction (an extreme value); the practical "
            "free-sifting threshold is R_at_P_p_0.99, the R at which P_p reaches 0.99");
    sum.add("triangulation", kind).add("constriction", to_string(options.constriction));
    sum.add("n_tangent_fallback", std::int64_t(census.n_tangent_fallback));
    sum.add("fraction_centre_outside", fraction_centre_outside);
    sum.add("R_at_P_p_0.99_tangent", tangent_stats.R_at_P_p_99).add("R_at_P_p_0.99_in_facet", in_facet_stats.R_at_P_p_99);
    sum.add("R_t_tangent", tangent_stats.R_t).add("R_t_in_facet", in_facet_stats.R_t);
    sum.add("source", in).add("band_low", band_low).add("band_high", band_high);
    sum.add("P_p", per_ratio(stats)).add("P_p_tangent", per_ratio(tangent_stats)).add("P_p_in_facet", per_ratio(in_facet_stats));
    sum.write(file);
    file.commit();
    std::cout << sum.json() << std::endl;
  });
}
