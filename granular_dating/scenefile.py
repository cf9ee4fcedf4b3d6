"""Scene files: the TOML description of one dating problem (format in ``docs/formats.md``).

A scene names the material, the cloud's number density (optional), the observations (a
CSV file or raw velocity samples in an ``.npz`` file, relative to the scene file) with
their units, the priors of the sampled parameters, the forward model and the sampler's
settings.  :func:`load_scene` reads and checks it all; every error is one line naming the
file and the table/key at fault.
"""

from __future__ import annotations

import logging
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import astropy.units as u
import numpy as np

from .base.textfile import read_scene_table
from .base.validation import InputError, as_unit
from .cloud.freezeout import expansion_from_table
from .cloud.materials import Material
from .cloud.scene import (
    CLOUD_QUANTITIES,
    Cloud,
    check_cloud_values,
    cloud_values,
    material_from_table,
    material_record,
    scene_law,
)
from .cloud.sizes import as_size_classes
from .inference import lawfit as _lawfit
from .inference import priors as _priors
from .inference.expansionfit import check_expansion_prior, check_expansion_prior_spec
from .inference.modelerror import check_choice as check_model_error
from .kinetics import MODELS
from .kinetics.mixture_table import TABLE_LAWS
from .observations import SAMPLE_KINDS, Observations, from_samples, read_csv
from .observations import data as _observations_data
from .observations.classes import (
    ClassObservations,
    csv_has_radius,
    from_class_samples,
    read_class_csv,
)

log = logging.getLogger(__name__)

#: Allowed top-level keys (tables) of a scene file.
TOP_LEVEL: tuple[str, ...] = (
    "name", "description", "material", "cloud", "observations", "priors", "model", "sampler",
)

#: ``[cloud]`` keys and units: :data:`granular_dating.cloud.scene.CLOUD_QUANTITIES`.  The fit uses
#: ``number_density`` (and its error) and, with its error ``grain_radius_err``, the
#: ``grain_radius`` (docs/dating.md, "What the user knows"); the others (the packaged
#: scenes carry them, docs/scenes.md) describe what the fit infers, and are checked like a
#: :class:`granular_dating.Cloud` (units, validity warnings) and recorded in the summary.

#: Keys of ``[observations]``.
OBSERVATION_KEYS: tuple[str, ...] = (
    "file", "samples", "time_unit", "temperature_unit", "velocity_unit", "kind", "radius_unit",
)

#: Keys of ``[cloud]`` that describe a polydisperse cloud's size classes
#: (:func:`granular_dating.cloud.sizes.as_size_classes`).
SIZE_KEYS: tuple[str, ...] = ("size_classes", "size_distribution")

#: Model names a scene may give: those of :data:`granular_dating.kinetics.MODELS`.
KNOWN_MODELS: tuple[str, ...] = tuple(MODELS)

#: Arrays of a raw-samples ``.npz`` file.
NPZ_ARRAYS: tuple[str, ...] = ("time", "velocity", "epoch")
#: Optional array of a raw-samples ``.npz`` file: the one-sigma errors of the velocities.
NPZ_OPTIONAL: tuple[str, ...] = ("velocity_error", "radius")

#: Most grains (rows of ``velocity``) in a raw-samples ``.npz`` file, all epochs together
#: (2.4 GB of 3-D float64 velocities); docs/limits.md.  The epochs are limited by
#: ``observations.MAX_EPOCHS``, the grains per epoch by ``observations.MAX_SAMPLES_PER_EPOCH``.
MAX_NPZ_GRAINS: int = 10**8


@dataclass(frozen=True, eq=False)
class SceneConfig:
    """Everything a scene file says, checked and converted.

    Attributes
    ----------
    name : str
        Scene name (default: the file's stem).
    path : Path
        The scene file.
    material : dict or None
        The raw ``[material]`` table (``{"preset": "water_ice"}`` or explicit values with
        units); None if absent.
    number_density : astropy.units.Quantity or None
        ``[cloud] number_density`` in m-3.
    number_density_err : astropy.units.Quantity or None
        Its one-sigma error in m-3 (then the number density is a sampled parameter).
    observations : Observations or ClassObservations
        The data (per size class when the CSV has a ``grain_radius`` column or the raw
        samples a ``radius`` array: :mod:`granular_dating.observations.classes`).
    priors : PriorSet
        Priors of the sampled parameters: the scene's ``[priors]`` merged into the defaults
        of :func:`granular_dating.inference.priors.default_priors`, in canonical order.
    model : str
        ``[model] name`` (default ``"auto"``).
    model_options : dict
        The other keys of ``[model]`` (options of the forward model; ``model_error``,
        ``"ignore"`` or ``"include"``, is the likelihood's: whether the model's stated error
        enters it, ``docs/dating.md``).
    sampler : dict
        The raw ``[sampler]`` table (``seed``, ``nwalkers``, ``max_steps``, ...).
    description : str
        Optional free text.
    grain_material : Material or None
        The ``[material]`` table interpreted
        (:func:`granular_dating.cloud.scene.material_from_table`: a known preset, known keys).
    cloud : dict
        The checked quantities of ``[cloud]`` (:func:`granular_dating.cloud.scene.cloud_values`;
        a ``velocity_dispersion`` becomes ``initial_temperature``) and what they imply
        (``delta``, ``tau_c0_s``, ``packing_fraction``, where they can be computed).
    warnings : tuple of str
        Validity warnings of the scene's descriptive values, as :class:`granular_dating.Cloud`
        gives them (:func:`granular_dating.cloud.scene.check_cloud_values`).
    expansion_time : astropy.units.Quantity or None
        ``[cloud] expansion_time`` or ``expansion = {radius, speed}`` (s): the cloud expands
        (:mod:`granular_dating.cloud.freezeout`) with this fixed ``t_e``; None: fixed volume,
        or ``t_e`` sampled when ``priors`` holds ``expansion_time``.
    law : SceneLaw or None
        ``[material] law`` (:func:`granular_dating.cloud.scene.scene_law`): the restitution law
        of the scene (``law.law``) and whether the file fixed its scale
        (``law.scale_given``; False: the fit samples the scale ``law_scale`` in m/s); None:
        the viscoelastic law with the material's ``A``.
    sizes : SizeClasses or None
        ``[cloud] size_classes`` or ``size_distribution``: a polydisperse cloud
        (:mod:`granular_dating.cloud.sizes`); None: identical grains.
    """

    name: str
    path: Path
    material: dict | None
    number_density: u.Quantity | None
    number_density_err: u.Quantity | None
    observations: Observations
    priors: _priors.PriorSet
    model: str = "auto"
    model_options: dict = field(default_factory=dict)
    sampler: dict = field(default_factory=dict)
    description: str = ""
    grain_material: Material | None = None
    cloud: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    expansion_time: u.Quantity | None = None
    law: Any = None
    sizes: Any = None

    def record(self) -> dict[str, Any]:
        """What ``summary.json`` records of the scene: the material, the ``[cloud]`` values
        (with units) and the validity warnings of the scene file."""
        cloud = {k: (f"{v.to_value(CLOUD_QUANTITIES[k]):.10g} {CLOUD_QUANTITIES[k]}"
                     if hasattr(v, "unit") else v) for k, v in self.cloud.items()}
        material = (None if self.grain_material is None
                    else material_record(self.grain_material))
        if material is not None and self.law is not None:
            material["law"] = self.law.record()
        if self.sizes is not None:
            cloud["sizes"] = self.sizes.record()
        return {
            "material": material,
            "cloud": cloud,
            "warnings": list(self.warnings),
        }


def load_scene(path: str | Path) -> SceneConfig:
    """Read and check a scene file.

    Parameters
    ----------
    path : str or Path
        The TOML scene file.

    Returns
    -------
    SceneConfig

    Raises
    ------
    InputError
        One line naming the file and the key (or, for the observations, the data file and
        its line/column): not TOML, unknown top-level key, bad unit, bad prior, missing
        observations file, ...
    OSError
        If the scene file cannot be read.
    """
    path = Path(path)
    src = str(path)
    try:
        table = read_scene_table(path)
    except InputError as err:
        if "not a valid TOML file" in str(err) and _looks_like_csv(path):
            raise InputError(
                f"{src}: not a valid TOML file but a CSV file of observations: read it with "
                f"granular_dating.observations.read_csv({src!r}, time_unit=..., "
                "temperature_unit=...) and fit the Observations, or name it in a scene's "
                "[observations] file = ... (docs/formats.md)") from None
        raise
    for key in table:
        if key not in TOP_LEVEL:
            raise InputError(f"{src}: unknown top-level key {key!r}; allowed: "
                             f"{', '.join(TOP_LEVEL)}")
    name = table.get("name", path.stem)
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{src}: name must be a non-empty string, got {name!r}")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise InputError(f"{src}: description must be a string")
    material = _material(table.get("material"), src)
    cloud_table = _table(table.get("cloud", {}), "cloud", src)
    sizes = _sizes(cloud_table, src)
    cloud_table = {k: v for k, v in cloud_table.items() if k not in SIZE_KEYS}
    cloud, n, n_err = _cloud(cloud_table, src)
    grain_material = (None if material is None
                      else material_from_table(material, f"{src}: [material]"))
    law = (None if material is None
           else scene_law(material, grain_material, f"{src}: [material]"))
    try:
        implied, checks = check_cloud_values(
            grain_material, cloud, None if law is None or not law.scale_given else law.law)
    except InputError as err:
        raise InputError(f"{src}: [cloud] {err}") from None
    if sizes is not None:
        implied, checks = _polydisperse_checks(grain_material, cloud, sizes, law, src)
    obs, msgs = _observations(table.get("observations"), path, sizes)
    checks = list(checks) + msgs
    for w in checks:
        log.warning("%s: %s", src, w)
    priors = _merge_priors(table.get("priors", {}), obs, n, n_err, src)
    model, options = _model(table.get("model", {}), src)
    sampler = _sampler(table.get("sampler", {}), src)
    expansion_time = expansion_from_table(cloud_table, src)
    if sizes is not None and expansion_time is not None:
        raise InputError(f"{src}: [cloud] a polydisperse cloud has a fixed volume (its "
                         "expanding model is not built); drop expansion_time")
    if expansion_time is not None and "expansion_time" in priors:
        raise InputError(f"{src}: the expansion time is fixed in [cloud] and sampled in "
                         "[priors] expansion_time; give one of them")
    log.debug("loaded scene %s: %r, priors:\n%s", src, obs, priors)
    return SceneConfig(
        name=name.strip(),
        path=path,
        material=material,
        number_density=n,
        number_density_err=n_err,
        observations=obs,
        priors=priors,
        model=model,
        model_options=options,
        sampler=sampler,
        description=description,
        grain_material=grain_material,
        cloud={**cloud, **implied},
        warnings=tuple(checks),
        expansion_time=expansion_time,
        law=law,
        sizes=sizes,
    )


def _sizes(cloud: Mapping[str, Any], src: str) -> Any:
    """The size classes of ``[cloud]`` (``size_classes`` or ``size_distribution``), or None."""
    given = {k: cloud[k] for k in SIZE_KEYS if k in cloud}
    if not given:
        return None
    if "grain_radius" in cloud:
        raise InputError(f"{src}: [cloud] give grain_radius (identical grains) or "
                         f"{' / '.join(SIZE_KEYS)} (size classes), not both")
    try:
        return as_size_classes(given.get("size_classes"), given.get("size_distribution"))
    except InputError as err:
        raise InputError(f"{src}: [cloud] {err}") from None


def _polydisperse_checks(material: Material | None, cloud: dict[str, Any], sizes: Any,
                         law: Any, src: str) -> tuple[dict[str, Any], list[str]]:
    """What a polydisperse ``[cloud]`` implies (``delta``, ``tau_c0_s``,
    ``packing_fraction``, where they can be computed) and its validity warnings, as a
    :class:`granular_dating.Cloud` of its size classes gives them (with ``[material] law``
    of a kind the mixture table takes, when the file gives its scale)."""
    law_obj = None
    if law is not None:
        kind = getattr(law, "law", law).kind
        if kind not in TABLE_LAWS:
            raise InputError(f"{src}: [material] law: a polydisperse cloud takes the "
                             f"{', '.join(TABLE_LAWS)} laws (the mixture table's), got kind "
                             f"{kind!r}; drop law or fit one size class")
        if not getattr(law, "scale_given", True):
            return {}, []  # the scale is sampled: no delta to imply
        law_obj = getattr(law, "law", law)
    n, t0 = cloud.get("number_density"), cloud.get("initial_temperature")
    if material is None or n is None or t0 is None or (
            law_obj is None and material.dissipative_constant is None):
        return {}, []
    try:
        c = Cloud(material, number_density=n, initial_temperature=t0, size_classes=sizes,
                  law=law_obj, warn=False)
    except InputError as err:
        raise InputError(f"{src}: [cloud] {err}") from None
    return ({"delta": c.delta, "tau_c0_s": float(c.tau_c0.to_value("s")),
             "packing_fraction": float(c.packing_fraction.value)}, c.validity_messages())


def _table(value: Any, key: str, src: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(f"{src}: [{key}] must be a table, got {value!r}")
    return dict(value)


def _unknown(table: Mapping[str, Any], allowed: tuple[str, ...], section: str, src: str) -> None:
    for key in table:
        if key not in allowed:
            raise InputError(f"{src}: [{section}] unknown key {key!r}; allowed: "
                             f"{', '.join(allowed)}")


def _material(value: Any, src: str) -> dict | None:
    if value is None:
        return None
    if isinstance(value, str):
        return {"preset": value}
    return _table(value, "material", src)


def _cloud(value: Any, src: str
           ) -> tuple[dict[str, u.Quantity], u.Quantity | None, u.Quantity | None]:
    """The checked ``[cloud]`` quantities, the number density and its error (m-3)."""
    cloud = cloud_values(_table(value, "cloud", src), f"{src}: [cloud]")
    n, n_err = cloud.get("number_density"), cloud.get("number_density_err")
    if n_err is not None and n is None:
        raise InputError(f"{src}: [cloud] number_density_err given without number_density")
    if "grain_radius_err" in cloud and "grain_radius" not in cloud:
        raise InputError(f"{src}: [cloud] grain_radius_err given without grain_radius")
    return cloud, n, n_err


#: The warning of raw samples without sizes for a polydisperse cloud.
NO_SIZES_WARNING: str = (
    "raw samples of a polydisperse cloud without grain radii: the speeds of a mixture of "
    "masses are a scale mixture of Gaussians (kurtosis Var(T/m)/Mean(T/m)^2, far above any "
    "Sonine a2), so a2 and T of all grains together are not those of any class; the fit "
    "treats them as identical grains and its dates are wrong. Give a radius per grain "
    "(array 'radius' in the samples file) to bin them into the size classes")


def _observations(value: Any, scene: Path, sizes: Any = None
                  ) -> tuple[Observations | ClassObservations, list[str]]:
    """The observations of ``[observations]`` and their warnings."""
    src = str(scene)
    if value is None:
        raise InputError(f"{src}: missing table [observations] (file = \"...csv\" and "
                         "time_unit = \"...\")")
    obs = _table(value, "observations", src)
    _unknown(obs, OBSERVATION_KEYS, "observations", src)
    where = f"{src}: [observations]"
    has_file, has_samples = "file" in obs, "samples" in obs
    if has_file == has_samples:
        raise InputError(f"{where}: give exactly one of 'file' (CSV) and 'samples' (npz)")
    if "time_unit" not in obs:
        raise InputError(f"{where}: missing key 'time_unit' (e.g. \"yr\")")
    tu = as_unit(f"{where} time_unit", obs["time_unit"], u.s)
    Tu = as_unit(f"{where} temperature_unit", obs.get("temperature_unit", "m2 / s2"),
                 u.m**2 / u.s**2)
    key = "file" if has_file else "samples"
    rel = obs[key]
    if not isinstance(rel, str) or not rel:
        raise InputError(f"{where} {key}: must be a file name, got {rel!r}")
    data = (scene.parent / rel) if not Path(rel).is_absolute() else Path(rel)
    try:
        found = data.is_file()
    except OSError as err:  # e.g. ENAMETOOLONG, EACCES on a parent directory
        raise InputError(f"{where} {key}: cannot use {_short(str(data))!r}: "
                         f"{err.strerror or err}") from None
    if not found:
        raise InputError(f"{where} {key}: {str(data)!r} not found (paths are relative to the "
                         "scene file)")
    ru = (None if "radius_unit" not in obs
          else as_unit(f"{where} radius_unit", obs["radius_unit"], u.m))
    if has_file:
        for k in ("velocity_unit", "kind"):
            if k in obs:
                raise InputError(f"{where} {k}: only used with 'samples' (raw velocities)")
        if csv_has_radius(data):
            if ru is None:
                raise InputError(f"{where}: the CSV has a grain_radius column; give "
                                 "radius_unit (e.g. \"m\")")
            return read_class_csv(data, time_unit=tu, temperature_unit=Tu, radius_unit=ru), []
        if ru is not None:
            raise InputError(f"{where} radius_unit: the CSV has no grain_radius column")
        return read_csv(data, time_unit=tu, temperature_unit=Tu), []
    if "velocity_unit" not in obs:
        raise InputError(f"{where}: missing key 'velocity_unit' (needed with 'samples')")
    vu = as_unit(f"{where} velocity_unit", obs["velocity_unit"], u.m / u.s)
    kind = obs.get("kind", "3d")
    if kind not in SAMPLE_KINDS:
        raise InputError(f"{where} kind: must be one of {', '.join(map(repr, SAMPLE_KINDS))}, "
                         f"got {kind!r}")
    temperature_unit = Tu if "temperature_unit" in obs else None
    out = read_samples_npz(data, kind=kind, time_unit=tu, velocity_unit=vu,
                           temperature_unit=temperature_unit, radius_unit=ru,
                           class_radius=sizes)
    msgs = [NO_SIZES_WARNING] if sizes is not None and sizes.K > 1 and isinstance(
        out, Observations) else []
    return out, msgs


def _looks_like_csv(path: Path) -> bool:
    """A ``.csv`` file, or one whose first line that is not a comment is a CSV header
    beginning with ``time`` (the observations CSV, docs/formats.md)."""
    if path.suffix.lower() == ".csv":
        return True
    try:
        with path.open(encoding="utf-8", errors="replace") as fh:
            for _, line in zip(range(50), fh, strict=False):
                text = line.strip()
                if text and not text.startswith("#"):
                    return text.lstrip("\ufeff").split(",")[0].strip() == "time"
    except OSError:
        return False
    return False


def _short(text: str, limit: int = 120) -> str:
    """``text`` cut to ``limit`` characters (with an ellipsis) for one-line messages."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_samples_npz(
    path: str | Path,
    *,
    kind: str = "3d",
    time_unit: str | u.UnitBase,
    velocity_unit: str | u.UnitBase,
    temperature_unit: str | u.UnitBase | None = None,
    radius_unit: Any = None,
    class_radius: Any = None,
) -> Observations | ClassObservations:
    """Observations from an ``.npz`` file of raw grain velocities.

    Layout (``docs/formats.md``): ``time`` shape ``(E,)``, the epochs; ``velocity`` shape
    ``(N, 3)`` (``kind="3d"``), ``(N, 2)`` (``"2d"``) or ``(N,)`` (``"los"``), the
    velocities of all grains; ``epoch`` shape ``(N,)`` integers in ``[0, E)``, the epoch
    of each grain; optionally ``velocity_error``, the one-sigma errors of the velocity
    components (``velocity_unit``), deconvolved from the moments
    (:func:`granular_dating.observations.from_samples`): shape ``(N,)`` per grain, the shape
    of ``velocity`` per grain and component, or ``(E,)`` per epoch.  No other arrays; no
    pickled objects.  At most ``observations.MAX_EPOCHS`` epochs and :data:`MAX_NPZ_GRAINS`
    grains, checked from the array headers before anything is loaded (docs/limits.md).
    With the optional array ``radius`` (``(N,)``, the radius of each grain in
    ``radius_unit``) the grains are binned into the size classes ``class_radius`` (a
    :class:`granular_dating.cloud.sizes.SizeClasses`) and the result is per class
    (:func:`granular_dating.observations.classes.from_class_samples`).
    """
    path = Path(path)
    src = str(path)
    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise ValueError("a single array, not an .npz archive")
        with npz:
            for k in npz.files:
                if k not in NPZ_ARRAYS + NPZ_OPTIONAL:
                    raise InputError(f"{src}: unknown array {k!r}; expected "
                                     f"{', '.join(NPZ_ARRAYS)} (and optionally "
                                     f"{', '.join(NPZ_OPTIONAL)})")
            for k in NPZ_ARRAYS:
                if k not in npz.files:
                    raise InputError(f"{src}: missing array {k!r} (need "
                                     f"{', '.join(NPZ_ARRAYS)})")
            present = NPZ_ARRAYS + tuple(k for k in NPZ_OPTIONAL if k in npz.files)
            shapes = {k: _npz_shape(npz, k) for k in present}
            _check_npz_shapes(shapes, src)
            arrays = {k: npz[k] for k in present}
    except InputError:
        raise
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as err:
        raise InputError(f"{src}: not a readable .npz file of arrays ({err})") from None
    t, v, e = arrays["time"], arrays["velocity"], arrays["epoch"]
    if t.ndim != 1 or t.size == 0 or t.dtype.kind not in "fiu":
        raise InputError(f"{src}: array 'time' must be a non-empty 1-D numeric array")
    if e.ndim != 1 or e.dtype.kind not in "iu":
        raise InputError(f"{src}: array 'epoch' must be a 1-D integer array")
    if v.dtype.kind not in "fiu" or v.shape[:1] != e.shape:
        raise InputError(f"{src}: array 'velocity' must be numeric with one row per entry of "
                         f"'epoch' ({e.size}), got shape {v.shape}")
    if e.size and (e.min() < 0 or e.max() >= t.size):
        raise InputError(f"{src}: array 'epoch' must hold indices in [0, {t.size})")
    samples = [v[e == i] for i in range(t.size)]
    errors = _npz_errors(arrays.get("velocity_error"), v, e, t.size, src)
    if "radius" in arrays:
        r = arrays["radius"]
        if r.shape != e.shape or r.dtype.kind not in "fiu":
            raise InputError(f"{src}: array 'radius' must hold one radius per grain "
                             f"({e.size}), got shape {r.shape}")
        if radius_unit is None or class_radius is None:
            raise InputError(f"{src}: array 'radius' needs [observations] radius_unit and "
                             "[cloud] size_classes or size_distribution (the classes to bin "
                             "the grains into)")
        if errors is not None and not isinstance(errors, list):
            errors = [np.asarray(errors[i]) for i in range(t.size)]
        cr = class_radius.radius.to_value(radius_unit)
        return from_class_samples(t, samples, [r[e == i] for i in range(t.size)],
                                  class_radius=cr, kind=kind, time_unit=time_unit,
                                  velocity_unit=velocity_unit, radius_unit=radius_unit,
                                  temperature_unit=temperature_unit, source=src,
                                  velocity_errors=errors)
    return from_samples(t, samples, kind=kind, time_unit=time_unit,
                        velocity_unit=velocity_unit, temperature_unit=temperature_unit,
                        source=src, velocity_errors=errors)


def _npz_errors(err: np.ndarray | None, v: np.ndarray, e: np.ndarray, n_epochs: int,
                src: str) -> Any:
    """The ``velocity_error`` array of a samples file as ``from_samples`` takes it."""
    if err is None:
        return None
    if err.dtype.kind not in "fiu":
        raise InputError(f"{src}: array 'velocity_error' must be numeric")
    if err.shape == (n_epochs,) and err.shape != v.shape[:1]:
        return np.asarray(err, dtype=float)  # one per epoch
    if err.shape in (v.shape, v.shape[:1]):
        return [err[e == i] for i in range(n_epochs)]  # per grain (and component)
    raise InputError(f"{src}: array 'velocity_error' has shape {err.shape}; need the shape "
                     f"of 'velocity' {v.shape}, one per grain ({v.shape[0]},) or one per "
                     f"epoch ({n_epochs},)")


def _npz_shape(npz: Any, key: str) -> tuple[int, ...]:
    """Shape of array ``key`` of an open ``NpzFile``, from its ``.npy`` header only."""
    member = key + ".npy" if key + ".npy" in npz.zip.namelist() else key
    with npz.zip.open(member) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, _ = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _, _ = np.lib.format.read_array_header_2_0(fh)
    return tuple(int(x) for x in shape)


def _check_npz_shapes(shapes: Mapping[str, tuple[int, ...]], src: str) -> None:
    """Refuse arrays beyond the size limits before they are loaded (docs/limits.md)."""
    max_epochs = _observations_data.MAX_EPOCHS
    n_t = int(np.prod(shapes["time"]))
    if n_t > max_epochs:
        raise InputError(f"{src}: array 'time' has {n_t} epochs; the number of epochs must be "
                         f"in [1, {max_epochs}] (MAX_EPOCHS, docs/limits.md)")
    for k in ("velocity", "epoch") + tuple(k for k in NPZ_OPTIONAL if k in shapes):
        sh = shapes[k]
        rows = sh[0] if sh else 1
        if rows > MAX_NPZ_GRAINS or len(sh) > 2 or (len(sh) == 2 and sh[1] > 3):
            raise InputError(f"{src}: array {k!r} has shape {sh}; at most {MAX_NPZ_GRAINS} "
                             "grains (MAX_NPZ_GRAINS, docs/limits.md) of at most 3 "
                             "components")


def write_samples_npz(path: str | Path, times: Any, samples: list[Any],
                      velocity_errors: Any = None) -> Path:
    """Write raw velocity samples (one array per epoch) in the layout of
    :func:`read_samples_npz`; ``velocity_errors``: the array ``velocity_error`` as that
    layout has it (per grain in the order of the concatenated samples, or per epoch).
    Returns the path."""
    path = Path(path)
    t = np.asarray(times, dtype=float)
    v = np.concatenate([np.asarray(s, dtype=float) for s in samples], axis=0)
    e = np.concatenate([np.full(len(s), i, dtype=np.int64) for i, s in enumerate(samples)])
    extra = {} if velocity_errors is None else {
        "velocity_error": np.asarray(velocity_errors, dtype=float)}
    with path.open("wb") as fh:
        np.savez(fh, time=t, velocity=v, epoch=e, **extra)
    return path


def _merge_priors(
    value: Any,
    obs: Observations,
    n: u.Quantity | None,
    n_err: u.Quantity | None,
    src: str,
) -> _priors.PriorSet:
    table = dict(_table(value, "priors", src))
    # the speed scale of a restitution law (a sampled one: the fit checks the law's scale)
    scale = {k: _lawfit.scale_prior(table.pop(k), where=f"{src}: [priors] {k}")
             for k in _lawfit.SCALE_PRIOR_NAMES if k in table}
    for key in table:
        if key not in _priors.PARAMETERS:
            raise InputError(f"{src}: [priors] unknown parameter {key!r}; known: "
                             f"{', '.join(_priors.PARAMETERS + _lawfit.SCALE_PRIOR_NAMES)}")
    units = _priors.parameter_units(obs)
    if "expansion_time" in table:  # a sampled expansion: times with units, t_e > 0
        check_expansion_prior_spec(table["expansion_time"], f"{src}: [priors] expansion_time")
    explicit = {
        k: _priors.from_spec(k, spec, unit=units[k], where=f"{src}: [priors] {k}")
        for k, spec in table.items()
    }
    sampled = ["impact_time", "delta", "tau_c0"]
    if obs.has_temperature or "initial_temperature" in explicit:
        sampled.append("initial_temperature")
    if isinstance(obs, ClassObservations):  # a polydisperse fit: q of the size classes
        sampled.append("size_index")
    elif n_err is not None or "number_density" in explicit:
        sampled.append("number_density")
    if "expansion_time" in explicit:
        check_expansion_prior(explicit["expansion_time"], f"{src}: [priors] expansion_time")
        sampled.append("expansion_time")
    out: dict[str, _priors.Prior] = {}
    for k in sampled:
        if k in explicit:
            out[k] = explicit[k]
            continue
        try:
            out[k] = _priors.default_prior(k, obs, number_density=n, number_density_err=n_err)
        except InputError as err:
            raise InputError(f"{src}: [priors] {err}") from None
    it = out["impact_time"]
    if it.support[1] > obs.time[0]:
        log.warning("%s: [priors] impact_time allows impacts after the first epoch (%g %s); "
                    "such ages are outside the model", src, obs.time[0], obs.time_unit)
    if len(scale) > 1:
        raise InputError(f"{src}: [priors] give law_scale or v_c, not both (the same scale)")
    return _priors.PriorSet({**out, **scale})


def _model(value: Any, src: str) -> tuple[str, dict[str, Any]]:
    if isinstance(value, str):
        value = {"name": value}
    model = _table(value, "model", src)
    name = model.pop("name", "auto")
    if not isinstance(name, str) or name not in KNOWN_MODELS:
        raise InputError(f"{src}: [model] name: unknown model {name!r}; known: "
                         f"{', '.join(sorted(KNOWN_MODELS))}")
    if "model_error" in model:  # "ignore" | "include": the likelihood's, not the model's
        check_model_error(model["model_error"], f"{src}: [model] model_error")
    return name, model


def _sampler(value: Any, src: str) -> dict[str, Any]:
    sampler = _table(value, "sampler", src)
    for key in ("seed", "nwalkers", "max_steps"):
        if key in sampler:
            x = sampler[key]
            if isinstance(x, bool) or not isinstance(x, int) or x < (0 if key == "seed" else 1):
                low = 0 if key == "seed" else 1
                raise InputError(f"{src}: [sampler] {key}: must be an integer >= {low}, "
                                 f"got {x!r}")
    return sampler


__all__ = ["SceneConfig", "load_scene", "read_samples_npz", "write_samples_npz", "TOP_LEVEL"]
