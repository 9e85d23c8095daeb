// Test one Barrett grasp on the paper's superquadric (e1, e2) = (1.0, 0.3) from C++: the object, a
// surface point and its outward normal, the grasp, and everything the result says about it.
//
// The printed numbers are exact (17 significant digits), so scripts/install_check.sh can compare
// this program built against an installed, moved prefix with the same program built in-tree.
#include <sqgrasp/grasp_tester.hpp>
#include <sqgrasp/superquadric.hpp>

#include <cmath>
#include <cstdio>
#include <exception>
#include <memory>

int main() {
  try {
    constexpr double kPi = 3.14159265358979323846;
    // The shipped hand is compiled into the library; $SQGRASP_HANDS_DIR/barrett.json overrides it.
    auto hand = std::make_shared<const sqgrasp::HandModel>(sqgrasp::HandModel::barrett());

    // Eq. (1) of the paper, scaled so its largest extent is 180 mm, meshed on the paper's 25 x 25 grid.
    const sqgrasp::Superquadric sq(1.0, 0.3);
    auto object = std::make_shared<const sqgrasp::GraspObject>(sq.mesh(), sqgrasp::Material::Metal);
    sqgrasp::GraspTester tester(hand, object);  // build once, then test any number of grasps

    // A grasp is a surface point with its outward normal (object frame, mm), a roll about the
    // approach and the Barrett spread (rad). Latitude eta and longitude omega pick the point.
    const double eta = 0.3, omega = 0.5;
    sqgrasp::GraspRequest request;
    request.point = sq.surface_point(eta, omega);
    request.normal = sq.normal(eta, omega);
    request.roll = 1.0;
    request.spread = 60.0 * kPi / 180.0;
    const sqgrasp::GraspResult r = tester.test(request);

    std::printf("hand: %s (%s)\n", hand->name().c_str(), hand->source().c_str());
    std::printf("object: superquadric e1 = %g, e2 = %g, %d vertices, %d faces\n", sq.e1(), sq.e2(),
                static_cast<int>(object->mesh().vertices.rows()), static_cast<int>(object->mesh().faces.rows()));
    std::printf("point: %.17g %.17g %.17g mm, normal %.17g %.17g %.17g\n", request.point.x(), request.point.y(),
                request.point.z(), request.normal.x(), request.normal.y(), request.normal.z());
    // status is an enum; status_name() gives its name ("ok", "no_contact", ...).
    std::printf("status: %s\n", sqgrasp::status_name(r.status));
    // link_mask has bit b set when hand link b touches; names come from the hand model.
    std::printf("links in contact:");
    for (int b = 0; b < hand->num_links(); ++b)
      if ((r.link_mask >> b) & 1u) std::printf(" %s", hand->links()[static_cast<size_t>(b)].name.c_str());
    std::printf("\n");
    // Contacts are object-side points with normals into the object, the link that made each one, and
    // the friction coefficient the quality used.
    std::printf("contacts: %zu\n", r.contacts.size());
    for (const sqgrasp::Contact& c : r.contacts)
      std::printf("  %-18s at %.17g %.17g %.17g mm, normal %.17g %.17g %.17g, mu %g\n",
                  hand->links()[static_cast<size_t>(c.link)].name.c_str(), c.position.x(), c.position.y(),
                  c.position.z(), c.normal.x(), c.normal.y(), c.normal.z(), c.mu);
    std::printf("dofs (deg):");
    for (int i = 0; i < r.dofs.size(); ++i)
      std::printf(" %s %.6f", hand->dofs()[static_cast<size_t>(i)].name.c_str(), r.dofs[i] * 180.0 / kPi);
    std::printf("\n");
    std::printf("quality (L1 epsilon): %.17g\n", r.quality);
    std::printf("volume: %.17g\n", r.volume);
    return 0;  // a grasp that does not hold is a result, not an error
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sqgrasp_example: %s\n", e.what());
    return 2;
  }
}
