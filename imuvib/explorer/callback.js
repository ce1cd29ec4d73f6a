const E = IMUVIB_EXPLORER;
const S = window.__imuvibExplorerSpec || (window.__imuvibExplorerSpec = JSON.parse(spec));
const ds = S.datasets[dataset.value], fam = S.families[family.value];
if (cb_obj === dataset) {
  f0.end = Math.floor(ds.fs / 2);
  f0.value = ds.f0;
}
// the cutoff slider spans what the family can design: the grid's pass edges for FIR/IIR, up to 0.45 fs otherwise
const cut = fam.cutoff || [2, null];
cutoff.start = cut[0];
cutoff.end = cut[1] === null ? Math.floor(0.45 * ds.fs) : cut[1];
if (cutoff.value > cutoff.end) cutoff.value = cutoff.end;
if (cutoff.value < cutoff.start) cutoff.value = cutoff.start;
if (cb_obj === family && fam.order.length) {
  order.title = fam.order_title;
  order.start = fam.order[0];
  order.end = fam.order[1];
  order.step = fam.order[2];
  order.value = fam.order[3];
}
const controls = {cutoff, order, f0, width, harmonics};
for (const k in controls) controls[k].visible = fam.controls.includes(k);
const state = {dataset: dataset.value, family: family.value, cutoff: cutoff.value, order: order.value, f0: f0.value,
               width: width.value, harmonics: harmonics.value};
const r = E.evaluate(S, state);
const db = (p) => 10 * Math.log10(Math.max(p, 1e-30)), s2 = ds.scale * ds.scale;
src_resp.data = {f: r.f, mag_db: r.mag.map((m) => 20 * Math.log10(Math.max(m, 1e-6))),
                 gd_ms: r.gd.map((g, i) => (r.mag[i] > 1e-3 ? 1e3 * g : NaN))};
src_sig.data = {t: ds.x.map((_, i) => ds.t0 + i / ds.fs), raw: ds.x.map((v) => v * ds.scale),
                filt: r.y.map((v) => v * ds.scale)};
src_psd.data = {f: r.psd_f, raw: r.psd_raw.map((p) => db(p * s2)), filt: r.psd_filt.map((p) => db(p * s2))};
band_box.left = ds.band[0];
band_box.right = ds.band[1];
const rows = E.readout(S, state, r);
numbers.text = "<table class='imuvib-explorer-numbers'>" +
  rows.map(([k, v]) => `<tr><th style='text-align:left;padding-right:1em'>${k}</th><td>${v}</td></tr>`).join("") +
  "</table>";
