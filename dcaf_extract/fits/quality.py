"""What the data can support of each extracted number (docs/method.md section 1.9).

Every parameter of ``benchmark.ecsv`` carries a flag (column ``<name>_flag``) saying
whether the data determine it, and the table's ``notes`` column says why for each one
that is not ``"ok"``. A number the data cannot give is NaN with the flag
``"unconstrained"``; a number that is only a limit, or that describes something other
than what its name says, keeps its value and says so. The flags, most severe first:

``unconstrained``
    NaN: the data cannot give it (no snapshot after the retention peak, too few stars).
``unphysical``
    The value contradicts what the data hold (SFE_region > 1; more gas inside the
    calibration radius than a Plummer sphere of mass M0 can hold).
``accretion``
    The gas left the retention radii mostly by turning into stars, not by flowing out:
    the value describes accretion onto the sinks, not gas expulsion.
``bound``
    The value lies at the edge of the series and is only a limit (t_ge at the last
    snapshot: the peak may come later; t_ge at t0: the peak may have come before).
``unresolved``
    Shorter than the snapshot spacing can resolve (t_exp below the cadence).
``few_stars``
    A birth fit from fewer stars than :data:`FEW_STARS`: a rough estimate.
``ok``
    Nothing found against it.

Pure Python; the checks that set the flags are where the numbers are made
(:mod:`dcaf_extract.fits.gasfit`, :mod:`dcaf_extract.pipeline.series_fits`).
"""

from dataclasses import dataclass, field

__all__ = [
    "FLAGS",
    "FEW_STARS",
    "FLAGGED_PARAMETERS",
    "DERIVED_FROM",
    "FitQualityWarning",
    "Quality",
    "flag_column",
]

#: The flags, most severe first, with what each means (one line, for the docs and notes).
FLAGS = {
    "unconstrained": "NaN: the data cannot give it",
    "unphysical": "contradicts what the data hold",
    "accretion": "describes gas turned into stars, not gas expulsion",
    "bound": "at the edge of the series: a limit, not a measurement",
    "unresolved": "shorter than the snapshot spacing resolves",
    "few_stars": "a birth fit from few stars: a rough estimate",
    "ok": "nothing found against it",
}

#: Birth fits from fewer stars than this are flagged ``few_stars``.
FEW_STARS = 30

#: The benchmark parameters that carry a ``<name>_flag`` column.
FLAGGED_PARAMETERS = (
    "F_ret_max",
    "t_ge",
    "t_exp",
    "tau_col",
    "R_pl_ge",
    "t_ff",
    "M0",
    "R_pl0",
    "M_star",
    "SFE",
    "SFE_region",
    "R_pl_star",
    "sigma0",
    "kappa_sigma",
    "eta_r",
    "eta_sigma",
)

#: Parameters computed from others: they inherit the most severe flag of their inputs.
DERIVED_FROM = {
    "tau_col": ("t_ge", "F_ret_max"),
    "R_pl_ge": ("F_ret_max",),
    "eta_r": ("R_pl_star",),
    "eta_sigma": ("sigma0",),
    "SFE": ("M_star",),
    "SFE_region": ("M_star",),
}


class FitQualityWarning(UserWarning):
    """A number of the extraction that the data do not fully support (one line)."""


def flag_column(name):
    """The benchmark column of a parameter's flag: ``<name>_flag``."""
    return f"{name}_flag"


def _severity(flag):
    return list(FLAGS).index(flag)


@dataclass
class Quality:
    """The flags and notes of one extraction.

    Attributes
    ----------
    flags : dict
        Parameter -> flag (one of :data:`FLAGS`); parameters not in it are "ok".
    notes : list of str
        One sentence per finding, each starting with the parameter (or quantity) it
        concerns: ``"t_exp: no snapshot after the retention peak ..."``.
    """

    flags: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def mark(self, parameter, flag, note):
        """Flag ``parameter`` (keeps the most severe of its flags) and add ``note``."""
        if flag not in FLAGS:
            raise ValueError(f"unknown flag {flag!r}; flags are {', '.join(FLAGS)}")
        old = self.flags.get(parameter, "ok")
        if _severity(flag) < _severity(old):
            self.flags[parameter] = flag
        text = f"{parameter}: {note}"
        if text not in self.notes:
            self.notes.append(text)

    def note(self, subject, text):
        """A finding that flags no parameter (e.g. the mass budget of the series)."""
        line = f"{subject}: {text}"
        if line not in self.notes:
            self.notes.append(line)

    def flag(self, parameter):
        """The flag of ``parameter`` ("ok" when nothing was found)."""
        return self.flags.get(parameter, "ok")

    def propagate(self):
        """Give each derived parameter (:data:`DERIVED_FROM`) the most severe flag of its
        inputs where that is more severe than its own."""
        for derived, inputs in DERIVED_FROM.items():
            for p in inputs:
                f = self.flag(p)
                if f != "ok" and _severity(f) < _severity(self.flag(derived)):
                    self.flags[derived] = f

    def columns(self):
        """``{<name>_flag: flag}`` for every parameter of :data:`FLAGGED_PARAMETERS`, and
        ``notes`` (the notes joined by ``" | "``; "" when there are none)."""
        self.propagate()
        out = {flag_column(p): self.flag(p) for p in FLAGGED_PARAMETERS}
        out["notes"] = " | ".join(self.notes)
        return out
