"""The figure names a scenario's ``figures:`` list may hold, in the order they are drawn.

The plotters are ``drake_energy_ctrl.analysis.plots`` (one per name); the
registry lives here, below the scenario loader, so that a scenario is checked
without the analysis layer.
"""

#: fig3, fig4, fig6, fig7: the paper's figures; overview: every signal of a run on one page.
FIGURES = ("fig3", "fig4", "fig6", "fig7", "overview")
