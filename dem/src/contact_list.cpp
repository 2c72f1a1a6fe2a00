// The candidate-pair list: building, binning by gap, the merge of a rebuild.
#include "contact_list.hpp"

#include <algorithm>

namespace milltwin::dem::detail {

void ContactList::resize_for_merge(std::size_t m) {
  a.resize(m); b.resize(m); pc.resize(m); pk.resize(m); rs2.resize(m); flags.resize(m); disp.resize(m); cold.resize(m);
  gap0.resize(m);
  size_slots();
}

void Candidates::clear() {
  a.clear(); b.clear(); pc.clear(); pk.clear(); rs2.clear(); gap0.clear();
}

void Candidates::push(int ia, int ib, int ipc, const PairK& k, double r2, double gap) {
  a.push_back(ia); b.push_back(ib); pc.push_back(ipc); pk.push_back(k); rs2.push_back(r2); gap0.push_back(gap);
}

void ContactList::bin_by_gap(double skin) {
  const std::size_t m = a.size();
  bin_width = skin / kGapBins;
  const double inv_w = 1.0 / bin_width;
  auto bin_of = [&](std::size_t k) {
    if (gap0[k] <= 0.0 || (flags[k] & kActive)) return 0;
    return 1 + std::min(kGapBins - 1, static_cast<int>(gap0[k] * inv_w));
  };
  bin_start.fill(0);
  for (std::size_t k = 0; k < m; ++k) ++bin_start[static_cast<std::size_t>(bin_of(k)) + 1];
  for (int q = 0; q <= kGapBins; ++q) bin_start[static_cast<std::size_t>(q) + 1] += bin_start[static_cast<std::size_t>(q)];
  std::array<int, kGapBins + 2> fill = bin_start;
  bin_items.resize(m);
  for (std::size_t k = 0; k < m; ++k)
    bin_items[static_cast<std::size_t>(fill[static_cast<std::size_t>(bin_of(k))]++)] = static_cast<int>(k);
  live.assign((m + 63) / 64, 0);
  live_bins = 0;
}

void ContactList::grow_live(double closing, double margin) {
  while (live_bins <= kGapBins &&
         (live_bins == 0 || static_cast<double>(live_bins - 1) * bin_width <= closing + margin)) {
    const auto q = static_cast<std::size_t>(live_bins);
    for (int e = bin_start[q]; e < bin_start[q + 1]; ++e) {
      const auto k = static_cast<std::size_t>(bin_items[static_cast<std::size_t>(e)]);
      live[k >> 6] |= std::uint64_t{1} << (k & 63);
    }
    ++live_bins;
  }
}

void ContactList::size_slots() {
  const std::size_t m = a.size();
  fa.resize(m); ta.resize(m); tb.resize(m); out.resize(m);
}

void ContactList::swap(ContactList& o) {
  a.swap(o.a); b.swap(o.b); pc.swap(o.pc); pk.swap(o.pk); rs2.swap(o.rs2); flags.swap(o.flags); disp.swap(o.disp);
  fa.swap(o.fa); ta.swap(o.ta); tb.swap(o.tb); out.swap(o.out); cold.swap(o.cold);
  gap0.swap(o.gap0);
}

void merge_part(const ContactList& old, std::size_t k0, std::size_t k1, const Candidates& part, ContactList& dest,
                std::size_t at, bool wall, std::vector<LostContact>& lost) {
  std::size_t k = k0;
  auto less = [](int a1, int b1, int a2, int b2) { return a1 != a2 ? a1 < a2 : b1 < b2; };
  auto lose = [&](std::size_t q) {
    if (old.flags[q] & kActive) lost.push_back({old.a[q], old.b[q], wall, old.cold[q]});
  };
  for (std::size_t c = 0; c < part.size(); ++c) {
    const std::size_t o = at + c;
    dest.a[o] = part.a[c];
    dest.b[o] = part.b[c];
    dest.pc[o] = part.pc[c];
    dest.pk[o] = part.pk[c];
    dest.rs2[o] = part.rs2[c];
    dest.gap0[o] = part.gap0[c];
    while (k < k1 && less(old.a[k], old.b[k], part.a[c], part.b[c])) lose(k++);
    if (k < k1 && old.a[k] == part.a[c] && old.b[k] == part.b[c]) {
      dest.disp[o] = old.disp[k];
      dest.cold[o] = old.cold[k];
      dest.flags[o] = static_cast<std::uint8_t>(old.flags[k] & kActive);
      ++k;
    } else {
      dest.disp[o] = Vec3{};
      dest.cold[o] = ContactCold{};
      dest.flags[o] = 0;
    }
  }
  for (; k < k1; ++k) lose(k);
}

}  // namespace milltwin::dem::detail
