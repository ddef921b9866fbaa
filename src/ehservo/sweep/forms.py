"""The value forms of a sweep spec's parameter tables, one small class each.

A parameter's value in a spec is a constant or a one-key table::

    beta = 1.4e9                          # Constant
    beta = { uniform = [1.2e9, 1.6e9] }   # Uniform: U(lo, hi) per run
    beta = { relative = [-0.2, 0.2] }     # Relative: default x (1 + U(lo, hi)) per run
    beta = { normal = [1.4e9, 1e8] }      # Normal: N(mean, sd) per run
    y_noise = { choice = [5e-6, 1e-5] }   # Choice: one of the values per run
    c1 = { grid = [40, 60] }              # Grid: one more axis of the combinations

Each form knows the values it can take (:meth:`Form.candidates`, what the spec validates
before any run), how a run draws it (:meth:`Form.draw`, from the run's generator) and
sample values of its type (:meth:`Form.type_samples`, what the Parquet schema's column type
is built from). :func:`parse_form` validates a value of the TOML and returns its form;
:func:`form_of` reads one already validated.
"""

from __future__ import annotations

import math

from ._base import SpecError, _is_num

__all__ = ["FORMS", "Choice", "Constant", "Form", "Grid", "Normal", "Relative", "Uniform",
           "form_of", "is_options_table", "parse_form"]


class Form:
    """A parameter's value in a spec (base class).

    Parameters
    ----------
    arg : object
        The form's argument as written in the spec (a constant, or the list of the form).
    """

    #: the form's key in the spec (``{ uniform = [...] }``), None for a constant
    key: str | None = None
    #: True for the forms that draw a real number (they need a numeric, non-integer field)
    continuous = False
    #: True for a grid (an axis of the combinations, not drawn)
    axis = False

    def __init__(self, arg):
        self.arg = arg

    def candidates(self, default) -> list:
        """Values the form can take, for validation: bounds, or every listed value.

        Parameters
        ----------
        default : object
            The field's default value (what ``relative`` scales), or None.
        """
        return list(self.arg)

    def draw(self, rng, default, grid_value):
        """The value of one run.

        Parameters
        ----------
        rng : numpy.random.Generator
            The run's generator (every form of the run draws from it, in one fixed order).
        default : object
            The field's default value (what ``relative`` scales), or None.
        grid_value : object
            The combination's value of this column (what a grid gives).
        """
        raise NotImplementedError

    def type_samples(self) -> list:
        """Values of the type the form gives (the Arrow type of its column is read from
        them): the listed values, or one float for the forms that draw real numbers."""
        return [0.5] if self.continuous else list(self.arg)

    def __repr__(self):
        return f"{type(self).__name__}({self.arg!r})"


class Constant(Form):
    """The same value in every run."""

    def candidates(self, default) -> list:  # noqa: ARG002 - Form's signature
        return [self.arg]

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        return self.arg

    def type_samples(self) -> list:
        return [self.arg]


class Uniform(Form):
    """``{ uniform = [lo, hi] }``: ``U(lo, hi)`` per run (same unit as the field)."""

    key = "uniform"
    continuous = True

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        return float(rng.uniform(self.arg[0], self.arg[1]))


class Relative(Form):
    """``{ relative = [lo, hi] }``: the default times ``1 + U(lo, hi)`` per run."""

    key = "relative"
    continuous = True

    def candidates(self, default) -> list:
        return [default * (1 + a) for a in self.arg]

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        return float(default * (1.0 + rng.uniform(self.arg[0], self.arg[1])))


class Normal(Form):
    """``{ normal = [mean, sd] }``: ``N(mean, sd^2)`` per run; validated at the mean."""

    key = "normal"
    continuous = True

    def candidates(self, default) -> list:  # noqa: ARG002 - Form's signature
        return [self.arg[0]]

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        return float(rng.normal(self.arg[0], self.arg[1]))


class Choice(Form):
    """``{ choice = [...] }``: one of the listed values per run, each as likely."""

    key = "choice"

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        v = self.arg[int(rng.integers(len(self.arg)))]
        return float(v) if _is_num(v) and not isinstance(v, int) else v


class Grid(Form):
    """``{ grid = [...] }``: one more axis; each combination takes one listed value."""

    key = "grid"
    axis = True

    def draw(self, rng, default, grid_value):  # noqa: ARG002 - Form's signature
        return grid_value


_CLASSES = {c.key: c for c in (Uniform, Relative, Normal, Choice, Grid)}
#: value forms of the parameter tables (their keys in the spec)
FORMS = tuple(_CLASSES)


def is_options_table(v) -> bool:
    """Whether ``v`` is a ``[table.NAME]`` sub-table (a dict that is not a value form)."""
    return isinstance(v, dict) and not set(v) & set(FORMS)


def form_of(val) -> Form:
    """The form of a value already validated by :func:`parse_form`."""
    if not isinstance(val, dict):
        return Constant(val)
    key, arg = next(iter(val.items()))
    return _CLASSES[key](arg)


def parse_form(where, val) -> Form:
    """Validate one value of the spec (a constant or a one-key table of :data:`FORMS`).

    Parameters
    ----------
    where : str
        The key in error messages (``"spec.toml: [plant] beta"``).
    val : object
        The value as read from the TOML.

    Returns
    -------
    Form
        Its form; :class:`SpecError` naming ``where`` when it is not one.
    """
    if not isinstance(val, dict):
        if isinstance(val, list):
            raise SpecError(f"{where}: a list is not a value; write {{ choice = [...] }} or "
                            f"{{ grid = [...] }}")
        if _is_num(val) and not math.isfinite(val):
            raise SpecError(f"{where}: must be finite, got {val!r}")
        return Constant(val)
    if len(val) != 1 or next(iter(val)) not in FORMS:
        raise SpecError(f"{where}: unknown form {sorted(val)}; use one of {list(FORMS)} "
                        f"(e.g. {{ uniform = [lo, hi] }})")
    form, arg = next(iter(val.items()))
    if not isinstance(arg, list) or not arg:
        raise SpecError(f"{where}: {form} needs a non-empty list, got {arg!r}")
    if _CLASSES[form].continuous:
        if len(arg) != 2 or not all(_is_num(a) and math.isfinite(a) for a in arg):
            raise SpecError(f"{where}: {form} needs two finite numbers, got {arg!r}")
        if form in ("uniform", "relative") and arg[0] > arg[1]:
            raise SpecError(f"{where}: {form} = [lo, hi] needs lo <= hi, got {arg!r}")
        if form == "normal" and arg[1] < 0:
            raise SpecError(f"{where}: normal = [mean, sd] needs sd >= 0, got {arg!r}")
        if form == "relative" and arg[0] <= -1:
            raise SpecError(f"{where}: relative = [lo, hi] needs lo > -1 (the factor 1 + lo "
                            f"must stay positive), got {arg!r}")
    return _CLASSES[form](arg)
