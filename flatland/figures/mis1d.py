"""Figure: MIS in one dimension (the course's first MIS slide), from :mod:`flatland.integrators.mis1d`.

``write(out_dir)`` draws ``mis1d.png``: the integrand and the two pdfs (log scale, so
that p_a's thin tail under the spike shows), the balance and power weights, the value
a sample contributes as a function of where it lands (f/p_a explodes in the spike:
the outlier; MIS divides by a mixture and stays bounded), and the variance table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..integrators import mis1d
from .page import pyplot_figure

LABELS = {"a": "p_a alone", "b": "p_b alone", "one_sample": "one-sample MIS  f / ((p_a+p_b)/2)",
          "balance": "multi-sample, balance", "power": "multi-sample, power (β = 2)"}
COLORS = {"a": "#2166ac", "b": "#d6604d", "one_sample": "#6a3d9a", "balance": "#1b7837",
          "power": "#b8860b"}


def orderings(table: dict) -> dict:
    """The variance orderings the figure claims, each evaluated (True = holds).

    Guaranteed for any f: ``balance_vs_one_sample`` (Var(balance) ≤ Var(one-sample)/2,
    with equality gap (μ_a − μ_b)²/8) and Veach's bound ``balance_vs_<x>``
    (Var(balance) ≤ Var(x) + I²/2 for x = a, b, power).  Expected here, not a theorem:
    ``power_vs_balance`` (Var(power) ≤ Var(balance)) and ``a_vs_balance``
    (Var(a) ≫ Var(balance): more than 100× at equal cost).
    """
    e = table["estimators"]
    I2 = table["integral"] ** 2
    v = {k: e[k]["variance"] for k in e}
    out = {
        "balance_vs_one_sample": v["balance"] <= v["one_sample"] / 2 + 1e-12,
        "balance_vs_one_sample_gap": v["one_sample"] / 2 - v["balance"],
        "balance_vs_a": v["balance"] <= v["a"] + I2 / 2,
        "balance_vs_b": v["balance"] <= v["b"] + I2 / 2,
        "balance_vs_power": v["balance"] <= v["power"] + I2 / 2,
        "power_vs_balance": v["power"] <= v["balance"],
        "a_vs_balance_ratio_per_sample": e["a"]["variance_per_sample"] / e["balance"]["variance_per_sample"],
    }
    out["a_vs_balance"] = out["a_vs_balance_ratio_per_sample"] > 100
    return out


def figure(pr: mis1d.Problem, table: dict):
    """The MIS-in-1D figure: the integrand and the pdfs, the weights, what a sample is
    worth, the claims, and the variance table."""
    I = table["integral"]
    x = np.linspace(0, 1, 4001)
    x = np.union1d(x, pr.mu2 + pr.sigma2 * np.linspace(-6, 6, 241))
    fig = pyplot_figure((14, 12.5))
    gs = fig.add_gridspec(3, 2, height_ratios=[1, 1, 0.56], hspace=0.42, wspace=0.2,
                          left=0.06, right=0.985, top=0.92, bottom=0.02)
    fig.suptitle("Multiple importance sampling in 1D: two techniques, each good at one part of f",
                 fontsize=16, fontweight="bold", x=0.06, ha="left")
    fig.text(0.06, 0.948, f"I = ∫₀¹ f(x) dx = {I:.6f} (exact).  p_a matches the broad bump but its "
             "Gaussian tail is thin under the spike; p_b matches the spike.", fontsize=11, color="#555")
    _plot_pdfs(fig.add_subplot(gs[0, 0]), pr, x, I)
    _plot_weights(fig.add_subplot(gs[0, 1]), pr, x, I)
    handles, labels = _plot_sample_values(fig.add_subplot(gs[1, 0]), pr, x, I)
    _explain(fig.add_subplot(gs[1, 1]), table, handles, labels)
    _variance_table(fig.add_subplot(gs[2, :]), table)
    return fig


def _plot_pdfs(ax, pr: mis1d.Problem, x, I: float):
    """The integrand (as the ideal pdf f / I) and the two pdfs, log scale."""
    f, pa, pb = pr.f(x), pr.p_a(x), pr.p_b(x)
    ax.fill_between(x, f / I, 1e-9, color="#bbbbbb", alpha=0.7, label="f(x) / I  (the ideal pdf)")
    ax.plot(x, pa, color=COLORS["a"], lw=2, label="p_a: normal, truncated")
    ax.plot(x, pb, color=COLORS["b"], lw=2, label="p_b: Cauchy, truncated")
    ax.plot(x, 0.5 * (pa + pb), color=COLORS["one_sample"], lw=1.2, ls="--", label="(p_a + p_b) / 2")
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 80)
    ax.set_xlim(0, 1)
    ax.set_title("the integrand and the two pdfs (log scale)", loc="left", fontsize=12)
    j = np.argmin(abs(x - pr.mu2))
    ax.annotate(f"p_a = {pa[j]:.3f} under the spike,\nwhere f / I = {f[j] / I:.1f}",
                xy=(pr.mu2, pa[j]), xytext=(0.52, 3e-3), fontsize=10, color=COLORS["a"],
                arrowprops=dict(arrowstyle="->", color=COLORS["a"]))
    ax.legend(loc="upper left", fontsize=9.5, frameon=False)
    ax.set_xlabel("x")


def _plot_weights(ax, pr: mis1d.Problem, x, I: float):
    """The balance and power weights of both techniques over x, f in grey behind them."""
    f = pr.f(x)
    wa_b, wb_b = pr.weights(x, "balance")
    wa_p, wb_p = pr.weights(x, "power")
    ax.plot(x, wa_b, color=COLORS["a"], lw=2, label="w_a balance = p_a / (p_a + p_b)")
    ax.plot(x, wb_b, color=COLORS["b"], lw=2, label="w_b balance")
    ax.plot(x, wa_p, color=COLORS["a"], lw=1.5, ls="--", label="w_a power = p_a² / (p_a² + p_b²)")
    ax.plot(x, wb_p, color=COLORS["b"], lw=1.5, ls="--", label="w_b power")
    ax2 = ax.twinx()
    ax2.fill_between(x, f / I, 0, color="#bbbbbb", alpha=0.35)
    ax2.set_yticks([])
    ax2.set_ylim(0, (f / I).max() * 1.05)
    ax.set_zorder(ax2.get_zorder() + 1)
    ax.patch.set_visible(False)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("MIS weights: each technique keeps the part it samples well (grey: f)",
                 loc="left", fontsize=12)
    ax.legend(loc="center left", fontsize=9.5, frameon=True, framealpha=0.9)
    ax.set_xlabel("x")


def _plot_sample_values(ax, pr: mis1d.Problem, x, I: float):
    """What one sample is worth where it lands, for every estimator; returns the legend's
    handles and labels (the legend goes in the next panel)."""
    f, pa, pb = pr.f(x), pr.p_a(x), pr.p_b(x)
    wa_b, wb_b = pr.weights(x, "balance")
    q = 0.5 * (pa + pb)
    ax.plot(x, f / pa, color=COLORS["a"], lw=2, label="f / p_a  (p_a alone)")
    ax.plot(x, f / pb, color=COLORS["b"], lw=1.5, label="f / p_b  (p_b alone)")
    ax.plot(x, f / q, color=COLORS["one_sample"], lw=2, label="f / ((p_a + p_b) / 2)  (one-sample MIS)")
    ax.plot(x, wa_b * f / pa, color=COLORS["balance"], lw=1.5, ls="--",
            label="w_a f / p_a  (balance, the a-sample)")
    ax.plot(x, wb_b * f / pb, color=COLORS["balance"], lw=1.5, ls=":",
            label="w_b f / p_b  (balance, the b-sample)")
    ax.axhline(I, color="k", lw=1, ls="-.", label="I")
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 1e3)
    ax.set_xlim(0, 1)
    ja = np.argmax(f / pa)
    ax.annotate(f"an outlier: a p_a sample in the spike\nis worth {(f / pa)[ja] / I:.0f} × I "
                f"(probability ≈ {pr.integrate(lambda t: pr.p_a(t) * (abs(t - pr.mu2) < 2 * pr.sigma2)):.1e})",
                xy=(x[ja], (f / pa)[ja]), xytext=(0.3, 150), fontsize=10, color=COLORS["a"],
                arrowprops=dict(arrowstyle="->", color=COLORS["a"]))
    ax.set_title("what one sample is worth, as a function of where it lands", loc="left", fontsize=12)
    ax.set_xlabel("x")
    return ax.get_legend_handles_labels()


def _explain(ax, table: dict, handles, labels):
    """The sample values' legend and what the figure claims, guaranteed or expected."""
    ax.axis("off")
    ax.legend(handles, labels, loc="upper left", fontsize=10, frameon=False,
              title="sample values (left)", title_fontsize=10, alignment="left")
    e = table["estimators"]
    o = orderings(table)
    ratio = o["a_vs_balance_ratio_per_sample"]
    text = (f"At equal cost (Var × samples), p_a alone is {ratio:.0f}× worse than balance MIS,\n"
            f"and {100 * e['a']['top_share']:.1f} % of its variance comes from 0.1 % of its samples:\n"
            "the rare hits of the spike.  p_b alone is poor everywhere over the bump\n"
            "(no outliers, just a bad match).  MIS divides f by a density that is\n"
            "large wherever either technique is good: no outliers, and the weights\n"
            "keep of each technique only the part it samples well.\n\n"
            "Guaranteed:\n"
            "  Var(balance) ≤ Var(one-sample) / 2: one sample from each is the mixture\n"
            f"    stratified by technique; the gap is (μ_a − μ_b)²/8 = {o['balance_vs_one_sample_gap']:.4f}\n"
            "  Var(balance) ≤ Var(any other weights) + I²/2  (Veach's theorem 9.2)\n"
            "Expected here, not a theorem:\n"
            f"  Var(power) = {e['power']['variance']:.4g} ≤ Var(balance) = {e['balance']['variance']:.4g}:\n"
            "    each technique is far better than the other wherever f is large.")
    ax.text(0.0, 0.5, text, fontsize=10.5, va="top", ha="left", transform=ax.transAxes)


def _variance_table(ax, table: dict):
    """Every estimator's mean, exact and empirical variance, cost and outliers."""
    e = table["estimators"]
    ax.axis("off")
    rows = []
    for name in mis1d.ESTIMATORS:
        r = e[name]
        rows.append([LABELS[name], f"{r['samples']}", f"{r['mean']:.5f} ± {r['mean_stderr']:.1g}",
                     f"{r['variance']:.4g}", f"{r['variance_empirical']:.4g}",
                     f"{r['variance_per_sample']:.4g}", f"{r['max_over_mean']:.0f}",
                     f"{100 * r['top_share']:.1f} %"])
    cols = ["estimator", "samples of x\nper estimate", f"mean of n = {table['n']:,}\nestimates",
            "Var, exact\n(quadrature)", "Var,\nempirical", "Var × samples\n(equal cost)",
            "largest\nsample / I", "share of Var from\nthe top 0.1 %"]
    tab = ax.table(cellText=rows, colLabels=cols, loc="upper center", cellLoc="center",
                   colWidths=[0.25, 0.09, 0.15, 0.1, 0.09, 0.1, 0.09, 0.12])
    tab.auto_set_font_size(False)
    tab.set_fontsize(10)
    tab.scale(1, 1.75)
    for (r, c), cell in tab.get_celld().items():
        cell.set_edgecolor("#cccccc")
        if r == 0:
            cell.set_text_props(fontweight="bold")
            cell.set_height(cell.get_height() * 1.4)
        elif c == 0:
            cell.set_text_props(color=COLORS[mis1d.ESTIMATORS[r - 1]], ha="left")
            cell._loc = "left"
    ax.set_title("variance of one primary estimate Y of I (all five are unbiased)",
                 loc="left", fontsize=12)


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write ``mis1d.png``; return {"files": [...], "data": {...}} (the variance table and orderings)."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pr = mis1d.Problem()
    table = mis1d.variance_table(pr, n=200_000 if quick else 2_000_000, seed=seed)
    fig = figure(pr, table)
    path = out / "mis1d.png"
    fig.savefig(path, dpi=100, facecolor="white")
    plt.close(fig)
    data = {**table, "orderings": orderings(table),
            "problem": {k: getattr(pr, k) for k in pr.__dataclass_fields__}}
    return {"files": [str(path)], "data": data}
