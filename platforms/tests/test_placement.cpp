// Placement: block is the identity, scattered is a seeded sample (deterministic), ranks of a
// node are consecutive; hostfiles and run files say the same.
#include "radixk/platforms/machine.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

namespace rp = radixk::platforms;

TEST(Placement, BlockFillsNodesInOrder) {
  const auto m = rp::load_machine("lens");
  const auto a = rp::allocate(m, 40);
  ASSERT_EQ(a.nodes.size(), 3u);  // 16 + 16 + 8
  EXPECT_EQ(a.nodes, (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_EQ(a.node_of_rank(0), 0u);
  EXPECT_EQ(a.node_of_rank(15), 0u);
  EXPECT_EQ(a.node_of_rank(16), 1u);
  EXPECT_EQ(a.node_of_rank(39), 2u);
  EXPECT_THROW(a.node_of_rank(40), rp::MachineError);
}

TEST(Placement, TorusCoordinatesAreDimensionZeroFastest) {
  const auto m = rp::load_machine("intrepid");
  const auto a = rp::allocate(m, 512);
  EXPECT_EQ(a.coords(0), (std::vector<unsigned>{0, 0, 0}));
  EXPECT_EQ(a.coords(1), (std::vector<unsigned>{1, 0, 0}));
  EXPECT_EQ(a.coords(8), (std::vector<unsigned>{0, 1, 0}));
  EXPECT_EQ(a.coords(64), (std::vector<unsigned>{0, 0, 1}));
  EXPECT_EQ(a.coords(511), (std::vector<unsigned>{7, 7, 7}));
  EXPECT_EQ(rp::network_hops(a, 0, 7), 1u);    // wrap-around
  EXPECT_EQ(rp::network_hops(a, 0, 4), 4u);
  EXPECT_EQ(rp::network_hops(a, 0, 292), 12u);  // (4,4,4)
  const auto mesh = rp::allocate(m, 64);
  EXPECT_EQ(rp::network_hops(mesh, 0, 3), 3u);   // no wrap in a mesh
  EXPECT_EQ(rp::network_hops(mesh, 0, 63), 9u);
}

TEST(Placement, ScatteredIsASeededSampleWithoutRepeats) {
  const auto m = rp::load_machine("jaguar");
  const auto a = rp::allocate(m, 1200);  // 100 nodes of 12 ranks
  ASSERT_EQ(a.nodes.size(), 100u);
  const std::set<std::size_t> distinct(a.nodes.begin(), a.nodes.end());
  EXPECT_EQ(distinct.size(), 100u);
  for (auto n : a.nodes) EXPECT_LT(n, a.positions);
  // Scattered, not a block: the nodes are spread over the whole torus.
  EXPECT_GT(*distinct.rbegin() - *distinct.begin(), 10000u);
  // Deterministic for a seed, different for another, and a prefix of a larger job's nodes.
  EXPECT_EQ(rp::allocate(m, 1200).nodes, a.nodes);
  rp::RunOptions other;
  other.seed = 7;
  EXPECT_NE(rp::allocate(m, 1200, other).nodes, a.nodes);
  const auto small = rp::allocate(m, 120);
  EXPECT_TRUE(std::equal(small.nodes.begin(), small.nodes.end(), a.nodes.begin()));
  // Ranks of one node are consecutive.
  EXPECT_EQ(a.node_of_rank(0), a.node_of_rank(11));
  EXPECT_NE(a.node_of_rank(11), a.node_of_rank(12));
}

TEST(Placement, ScatteredSequenceIsPinned) {
  // The sample depends only on mt19937_64 (specified by the standard) and our own bounded
  // draw, so it is the same on every platform: pinned to catch accidental changes.
  const auto m = rp::load_machine("jaguar");
  const auto a = rp::allocate(m, 36);
  const std::vector<std::size_t> first(a.nodes.begin(), a.nodes.end());
  rp::RunOptions opt;
  opt.placement = rp::PlacementPolicy::Scattered;
  opt.seed = 2010;
  EXPECT_EQ(rp::allocate(m, 36, opt).nodes, first);
  ASSERT_EQ(first.size(), 3u);
  EXPECT_EQ(first, (std::vector<std::size_t>{10391, 2774, 8969}));
}

TEST(RunFiles, HostfileAndResolvedMachineAgree) {
  const auto m = rp::load_machine("jaguar");
  const auto dir = std::filesystem::temp_directory_path() / "radixk-runfiles-test";
  std::filesystem::remove_all(dir);
  const auto f = rp::write_run_files(m, 30, dir.string());
  std::ifstream hosts(f.hostfile_path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(hosts, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 30u);
  for (int r = 0; r < 30; ++r) EXPECT_EQ(lines[r], rp::host_name(f.allocation.node_of_rank(r)));
  const auto back = rp::load_run(f.machine_file);
  EXPECT_EQ(back.allocation.nodes, f.allocation.nodes);
  EXPECT_EQ(back.allocation.dims, f.allocation.dims);
  EXPECT_EQ(back.machine.name, "jaguar");
  std::ifstream opts(f.options_path);
  std::string all((std::istreambuf_iterator<char>(opts)), {});
  for (const char* o : {"network/model:CM02", "smpi/privatization:no", "contexts/guard-size:0",
                        "smpi/send-is-detached-thresh:0", "smpi/simulate-computation:no", "smpi/coll-selector:ompi",
                        "network/crosstraffic:0", "smpi/host-speed:10400000000f", "surf/precision:7.7e-08",
                        "smpi/wtime:0"})
    EXPECT_NE(all.find(o), std::string::npos) << o;
  ASSERT_EQ(f.env.size(), 1u);
  EXPECT_EQ(f.env[0].first, "RADIXK_MACHINE_FILE");
  const auto cmd = rp::smpirun_command(f, "./prog", {"a"});
  EXPECT_EQ(cmd[1], "-platform");
  EXPECT_EQ(cmd.back(), "a");
  std::filesystem::remove_all(dir);
}

TEST(RunFiles, SolverPrecisionIsTheSmallestLatency) {
  // jaguar: 77 ns per hop; intrepid: 90 ns per hop; lens: intranode 0.5 us < NIC 2.05 us.
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(rp::load_machine("jaguar")), 77e-9);
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(rp::load_machine("intrepid")), 90e-9);
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(rp::load_machine("lens")), 0.5e-6);
  auto m = rp::load_machine("eureka");
  m.intranode.latency.si = 0;
  m.nic.latency.si = 0;
  m.switch_spec->latency.si = 0;
  m.link.latency.si = 0;
  m.router_latency.si = 0;
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(m), 1e-6);  // no latency at all: the 1 us cap
  m.nic.latency.si = 5e-6;
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(m), 1e-6);  // never coarser than 1 us
  m.nic.latency.si = 1e-12;
  EXPECT_DOUBLE_EQ(rp::solver_time_precision(m), 1e-9);  // never finer than SimGrid's default
}

TEST(Nic, CanBindOnlyWhenItCarriesLessThanTheNodesLinks) {
  auto in = rp::load_machine("intrepid");
  for (int p : {8, 64, 512, 1024, 32768}) EXPECT_FALSE(rp::nic_can_bind(in, rp::allocate(in, p))) << p;
  const auto a512 = rp::allocate(in, 512);
  in.nic.bandwidth.si = 2.5e9;  // less than 6 x 425 MB/s
  EXPECT_TRUE(rp::nic_can_bind(in, a512));
  in.nic.bandwidth.si = 2.55e9;
  in.nic.sharing = rp::Sharing::Shared;  // both directions share it: needs 2 x 2.55 GB/s
  EXPECT_TRUE(rp::nic_can_bind(in, a512));
  in.nic.bandwidth.si = 5.1e9;
  EXPECT_FALSE(rp::nic_can_bind(in, a512));
  in.nic.sharing = rp::Sharing::FatPipe;  // a per-flow cap: binds only below one link's bandwidth
  in.nic.bandwidth.si = 425e6;
  EXPECT_FALSE(rp::nic_can_bind(in, a512));
  in.nic.bandwidth.si = 400e6;
  EXPECT_TRUE(rp::nic_can_bind(in, a512));
  const auto ja = rp::load_machine("jaguar");  // SeaStar 2 GB/s for 12 cores < 6 x 4.8 GB/s
  EXPECT_TRUE(rp::nic_can_bind(ja, rp::allocate(ja, 120)));
  for (const char* flat : {"lens", "eureka"}) {  // the NIC is a cluster node's only link
    const auto m = rp::load_machine(flat);
    EXPECT_TRUE(rp::nic_can_bind(m, rp::allocate(m, 32))) << flat;
  }
  // Expected routes keep the NIC's latency and say whether the solver sees it.
  const auto r = rp::expected_route(rp::load_machine("intrepid"), rp::allocate(rp::load_machine("intrepid"), 512), 0, 1);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_FALSE(r.front().in_solver);
  EXPECT_TRUE(r[1].in_solver);
  EXPECT_DOUBLE_EQ(r.front().latency + r[1].latency + r.back().latency, 0.4e-6 + 90e-9);
}

TEST(RunFiles, EditedAllocationIsRejected) {
  const auto m = rp::load_machine("lens");
  const auto dir = std::filesystem::temp_directory_path() / "radixk-runfiles-edit";
  const auto f = rp::write_run_files(m, 20, dir.string());
  auto j = nlohmann::ordered_json::parse(std::ifstream(f.machine_file));
  j["run"]["nodes"][0] = 5;
  std::ofstream(f.machine_file) << j.dump();
  EXPECT_THROW(rp::load_run(f.machine_file), rp::MachineError);
  std::filesystem::remove_all(dir);
}

// ---- every placement puts the right ranks on each node -------------------------------------

namespace {
/// Ranks of each node position, from node_of_rank.
std::map<std::size_t, std::vector<int>> ranks_by_node(const rp::Allocation& a) {
  std::map<std::size_t, std::vector<int>> m;
  for (int r = 0; r < a.procs; ++r) m[a.node_of_rank(r)].push_back(r);
  return m;
}
rp::RunOptions with(rp::PlacementPolicy p, int rpn, const std::string& order = "") {
  rp::RunOptions o;
  o.placement = p;
  o.ranks_per_node = rpn;
  if (!order.empty()) o.mapping_order = order;
  return o;
}
}  // namespace

TEST(PlacementPolicies, BlockAndCyclicForManyShapes) {
  const auto lens = rp::load_machine("lens");  // 16 cores
  for (int p : {1, 2, 7, 13, 16, 31, 37, 64, 101, 128, 257})
    for (int rpn : {1, 3, 5, 7, 16}) {
      if ((p + rpn - 1) / rpn > 32) continue;
      const int n = (p + rpn - 1) / rpn;
      const auto b = rp::allocate(lens, p, with(rp::PlacementPolicy::Block, rpn));
      const auto c = rp::allocate(lens, p, with(rp::PlacementPolicy::Cyclic, rpn));
      ASSERT_EQ(b.nodes.size(), static_cast<std::size_t>(n)) << p << " " << rpn;
      ASSERT_EQ(c.nodes.size(), static_cast<std::size_t>(n)) << p << " " << rpn;
      for (int r = 0; r < p; ++r) {
        EXPECT_EQ(b.node_of_rank(r), static_cast<std::size_t>(r / rpn)) << "block p=" << p << " rpn=" << rpn;
        EXPECT_EQ(c.node_of_rank(r), static_cast<std::size_t>(r % n)) << "cyclic p=" << p << " rpn=" << rpn;
      }
      // No node holds more than rpn ranks; the fullest holds ceil(p / n).
      for (const auto* a : {&b, &c})
        for (const auto& [node, ranks] : ranks_by_node(*a)) EXPECT_LE(ranks.size(), static_cast<std::size_t>(rpn));
      EXPECT_EQ(b.max_ranks_on_node(), std::min(rpn, p)) << p << " " << rpn;
      EXPECT_EQ(c.max_ranks_on_node(), (p + n - 1) / n) << p << " " << rpn;
    }
}

TEST(PlacementPolicies, BlueGeneMappingOrders) {
  const auto m = rp::load_machine("intrepid");  // 4 cores; 64 nodes = 4x4x4 mesh, 512 = 8x8x8
  for (int p : {2, 7, 13, 64, 97, 128, 256, 509})
    for (int rpn : {1, 2, 3, 4}) {
      if ((p + rpn - 1) / rpn > 512) continue;
      // TXYZ: the node is filled first, nodes in XYZ order: the same as block.
      const auto t = rp::allocate(m, p, with(rp::PlacementPolicy::Mapping, rpn, "TXYZ"));
      const auto b = rp::allocate(m, p, with(rp::PlacementPolicy::Block, rpn));
      for (int r = 0; r < p; ++r) EXPECT_EQ(t.node_of_rank(r), b.node_of_rank(r)) << "TXYZ p=" << p << " rpn=" << rpn;
      // XYZT: rank r on node r mod (X Y Z) of the partition, core r / (X Y Z).
      const auto x = rp::allocate(m, p, with(rp::PlacementPolicy::Mapping, rpn, "XYZT"));
      const std::size_t nodes = std::size_t{x.dims[0]} * x.dims[1] * x.dims[2];
      for (int r = 0; r < p; ++r) EXPECT_EQ(x.node_of_rank(r), static_cast<std::size_t>(r) % nodes) << "XYZT p=" << p;
      EXPECT_EQ(x.nodes.size(), std::min<std::size_t>(nodes, static_cast<std::size_t>(p)));
      EXPECT_EQ(x.max_ranks_on_node(), static_cast<int>((static_cast<std::size_t>(p) + nodes - 1) / nodes));
      // ZYXT: z fastest, then y, then x.
      const auto z = rp::allocate(m, p, with(rp::PlacementPolicy::Mapping, rpn, "ZYXT"));
      const unsigned X = z.dims[0], Y = z.dims[1], Z = z.dims[2];
      for (int r = 0; r < p; ++r) {
        const std::size_t u = static_cast<std::size_t>(r);
        const std::size_t zc = u % Z, yc = (u / Z) % Y, xc = (u / (std::size_t{Z} * Y)) % X;
        EXPECT_EQ(z.node_of_rank(r), xc + X * (yc + Y * zc)) << "ZYXT p=" << p << " r=" << r;
      }
      for (const auto* a : {&t, &x, &z})
        for (const auto& [node, ranks] : ranks_by_node(*a)) {
          EXPECT_LE(ranks.size(), static_cast<std::size_t>(rpn));
          EXPECT_LT(node, a->positions);
        }
    }
  // The machine's default is XYZT, which in SMP mode (1 rank per node) is block.
  const auto d = rp::allocate(m, 300);
  EXPECT_EQ(d.placement, rp::PlacementPolicy::Mapping);
  for (int r = 0; r < 300; ++r) EXPECT_EQ(d.node_of_rank(r), static_cast<std::size_t>(r));
}

TEST(PlacementPolicies, RunFilesKeepThePlacement) {
  const auto m = rp::load_machine("intrepid");
  const auto dir = std::filesystem::temp_directory_path() / "radixk-placement-xyzt";
  const auto f = rp::write_run_files(m, 37, dir.string(), with(rp::PlacementPolicy::Mapping, 4, "XYZT"));
  std::ifstream in(f.hostfile_path);
  std::string line;
  int r = 0;
  while (std::getline(in, line)) EXPECT_EQ(line, rp::host_name(f.allocation.node_of_rank(r++)));
  EXPECT_EQ(r, 37);
  const auto back = rp::load_run(f.machine_file);
  EXPECT_EQ(back.allocation.placement, rp::PlacementPolicy::Mapping);
  EXPECT_EQ(back.allocation.mapping_order, "XYZT");
  EXPECT_EQ(back.allocation.rank_nodes, f.allocation.rank_nodes);
  std::filesystem::remove_all(dir);
}

TEST(MemoryLink, InRoutesOnlyWhereItCanBind) {
  const auto lens = rp::load_machine("lens");
  const auto a = rp::allocate(lens, 32);  // 2 nodes of 16
  ASSERT_TRUE(rp::memory_can_bind(lens, a));
  // On-node: the pair cap, the node's shared-memory path at all cores / (2 copies), the memory.
  const auto on = rp::expected_route(lens, a, 0, 0);
  ASSERT_EQ(on.size(), 3u);
  EXPECT_EQ(on[0].name, "loopback-node-0");
  EXPECT_EQ(on[1].name, "shm-node-0");
  EXPECT_DOUBLE_EQ(on[1].bandwidth, lens.memory.sustained_all_cores.si / (2 * lens.onnode_mpi.copies.si));
  EXPECT_EQ(on[2].name, "memory-node-0");
  // Off-node: the memory of each end once (the NIC reads and writes node memory), the source's
  // after its NIC (never first: the order SimGrid 3.32's lazy re-solve needs, simgrid_builder.cpp).
  const auto off = rp::expected_route(lens, a, 0, 1);
  ASSERT_GE(off.size(), 2u);
  EXPECT_EQ(off[0].name, "nic-node-0_UP");
  EXPECT_EQ(off[1].name, "memory-node-0");
  EXPECT_EQ(off.back().name, "memory-node-1");
  // Intrepid in SMP mode: everything the torus can carry in and out (2 x 2.55 GB/s) stays below
  // the node's sustained memory bandwidth, so the link can never bind and is left out.
  const auto in = rp::load_machine("intrepid");
  const auto ia = rp::allocate(in, 512);
  EXPECT_EQ(rp::memory_can_bind(in, ia), 2 * 6 * in.link.bandwidth.si >= in.memory.sustained_all_cores.si);
  rp::RunOptions vn;
  vn.ranks_per_node = 4;
  EXPECT_TRUE(rp::memory_can_bind(in, rp::allocate(in, 512, vn)));
}

// The model engine identifies a route's links by key (expected_route_keys): two links must have
// the same key exactly when the platform gives them the same name, on every kind of network
// (split and shared torus links, split and shared NICs, memory and on-node links, a switch).
TEST(RouteKeys, SameKeyExactlyWhenSameName) {
  for (const char* name : {"intrepid", "jaguar", "lens", "eureka"}) {
    const auto m = rp::load_machine(name);
    for (int p : {64, 240, 512}) {  // intrepid: a mesh, then tori
      const auto a = rp::allocate(m, p);
      std::map<std::uint64_t, std::string> name_of;
      std::map<std::string, std::uint64_t> key_of;
      std::size_t links = 0;
      for (int r = 0; r < a.procs; r += 7)
        for (int q = 0; q < a.procs; q += 5) {
          const auto na = a.node_of_rank(r), nb = a.node_of_rank(q);
          const auto named = rp::expected_route(m, a, na, nb);
          std::vector<rp::RouteLinkKey> keyed;
          rp::expected_route_keys(m, a, na, nb, keyed);
          ASSERT_EQ(named.size(), keyed.size()) << name;
          for (std::size_t i = 0; i < named.size(); ++i) {
            ++links;
            EXPECT_EQ(rp::route_link_name(keyed[i].key), named[i].name);
            EXPECT_EQ(keyed[i].bandwidth, named[i].bandwidth);
            EXPECT_EQ(keyed[i].latency, named[i].latency);
            EXPECT_EQ(keyed[i].in_solver, named[i].in_solver);
            const auto [kn, kadded] = name_of.emplace(keyed[i].key, named[i].name);
            EXPECT_EQ(kn->second, named[i].name) << name << " p=" << p << ": one key, two names";
            const auto [nk, nadded] = key_of.emplace(named[i].name, keyed[i].key);
            EXPECT_EQ(nk->second, keyed[i].key) << name << " p=" << p << ": one name, two keys";
          }
        }
      EXPECT_GT(links, 100u);
      EXPECT_EQ(name_of.size(), key_of.size()) << name << " p=" << p;
    }
  }
  EXPECT_THROW(rp::route_link_name(0), rp::MachineError);
}
