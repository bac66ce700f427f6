"""The settings layer (breakups.settings) and the configs built on it: units, ranges, unknown keys
naming the file, and the TOML round trip of every config."""
import math
from dataclasses import dataclass
from typing import ClassVar

import astropy.units as u
import pytest

from breakups.settings import (Settings, check_integer, check_keys, check_number, choice, flag, integer, number,
                               numbers, quantity, table)


@dataclass(frozen=True)
class Inner(Settings):
    TABLE: ClassVar[str] = "outer.inner"
    gap: float = number(2.0, low=1.0)


@dataclass(frozen=True)
class Outer(Settings):
    TABLE: ClassVar[str] = "outer"
    length: float = number(1e3, "m", low=0.0, low_open=True)
    age: float = number(4.5e9 * 3.15576e7, "s", low=0.0)
    ratio: float = number(0.5, low=0.0, high=1.0, high_open=True)
    speed: float | None = number(None, "m/s", low=0.0, optional=True)
    factor: float = number(30.0, low=1.0, low_open=True, allow_inf=True)
    count: int = integer(3, low=1, high=10)
    on: bool = flag(True)
    mode: str = choice("a", ("a", "b"))
    times: tuple = numbers((1.0, 2.0), "s")
    inner: Inner = table(Inner)


def test_quantities_strings_and_numbers_convert_to_the_unit_asked_for():
    assert quantity("10 km", "m", "x") == 1e4
    assert quantity("1.4 Gyr", "yr", "x") == pytest.approx(1.4e9)
    assert quantity(3 * u.km / u.s, "m/s", "x") == 3e3
    assert quantity(7, "m", "x") == 7.0
    assert quantity("inf", "", "x") == math.inf and quantity("-inf", "", "x") == -math.inf
    o = Outer(length="2 km", age="1 Gyr", times=[1 * u.min, 2 * u.min], speed=5 * u.km / u.s)
    assert (o.length, o.times, o.speed) == (2e3, (60.0, 120.0), 5e3)
    assert o.age == pytest.approx(1e9 * 365.25 * 86400)
    with pytest.raises(ValueError, match=r"outer.length must be convertible to m, got unit kg"):
        Outer(length=5 * u.kg)
    with pytest.raises(ValueError, match=r"x must be a number or a quantity such as '1.4 Gyr' in m"):
        quantity("ten metres", "m", "x")


@pytest.mark.parametrize("change, match", [
    (dict(length=0.0), r"^outer.length must be finite and > 0 m, got 0$"),
    (dict(length=float("nan")), r"outer.length must be finite and > 0 m, got nan"),
    (dict(length=math.inf), r"outer.length must be finite and > 0 m, got inf"),
    (dict(ratio=1.0), r"outer.ratio must be in \[0, 1\), got 1"),
    (dict(factor=1.0), r"outer.factor must be finite and > 1 or inf, got 1"),
    (dict(count=11), r"outer.count must be an integer in \[1, 10\], got 11"),
    (dict(count=2.5), r"outer.count must be an integer in \[1, 10\], got 2.5"),
    (dict(count=True), r"outer.count must be an integer"),
    (dict(on=1), r"outer.on must be true or false, got 1"),
    (dict(mode="c"), r"outer.mode must be one of a, b; got 'c'"),
    (dict(times=[1.0, float("nan")]), r"outer.times must be a list of finite numbers in s"),
    (dict(inner={"gap": 0.5}), r"outer.inner.gap must be finite and >= 1, got 0.5"),
    (dict(inner={"gaps": 2.0}), r"unknown key\(s\) gaps in \[outer.inner\] \(allowed: gap\)"),
])
def test_bad_values_get_one_line_naming_the_parameter_and_its_range(change, match):
    with pytest.raises(ValueError, match=match) as exc:
        Outer(**change)
    assert "\n" not in str(exc.value)


def test_inf_is_allowed_only_where_declared():
    assert Outer(factor=math.inf).factor == math.inf and Outer(factor="inf").factor == math.inf
    assert check_number(5.0, "x", low=0.0) == 5.0
    with pytest.raises(ValueError, match="x must be finite and >= 0, got inf"):
        check_number(math.inf, "x", low=0.0)
    assert check_integer(4.0, "n", 1) == 4
    with pytest.raises(ValueError, match=r"unknown key\(s\) b, c in \[t\] \(allowed: a\)"):
        check_keys({"a": 1, "b": 2, "c": 3}, {"a"}, "[t]")


def test_arrays_are_checked_element_by_element_with_the_same_messages():
    """check_values (arrays; fits.units.positive and in_range) and check_number (one value) share
    one range test and one message format."""
    import numpy as np
    from astropy import units as u

    from breakups.settings import check_number, check_values
    from fits.units import in_range, positive

    assert np.array_equal(check_values([1, 2] * u.km, "d", "m", 0.0, low_open=True), [1e3, 2e3])
    with pytest.raises(ValueError, match=r"^d must be finite and > 0 m, got \[ 1\.  2\. -1\.\]$"):
        positive([1.0, 2.0, -1.0], "m", "d")
    with pytest.raises(ValueError, match=r"^d must be finite and > 0 m, got 0$"):
        check_number(0.0, "d", "m", 0.0, low_open=True)
    with pytest.raises(ValueError, match=r"^phi must be in \[0, 90\) deg, got 6 values, e.g. min 0, max 90$"):
        in_range(np.linspace(0, 90, 6), "deg", "phi", 0.0, 90.0, include_high=False)
    with pytest.raises(ValueError, match="^x must not be empty$"):
        check_values([], "x")
    assert check_values([1.0, np.inf], "t", "s", 0.0, allow_inf=True)[1] == np.inf
    with pytest.raises(ValueError, match=r"finite and >= 0 s or inf, got \[ 1. nan\]"):
        check_values([1.0, np.nan], "t", "s", 0.0, allow_inf=True)


def test_toml_round_trip_and_errors_that_name_the_file(tmp_path):
    o = Outer(length="2 km", speed=None, factor=math.inf, times=(), inner=Inner(gap=3.0))
    path = o.write_toml(tmp_path / "o.toml", "a header")
    text = path.read_text()
    assert text.startswith("# a header\n") and "speed" not in text and "factor = inf" in text
    assert "[inner]" in text
    assert Outer.from_toml(path) == o
    assert Outer.from_toml("length = 3.0\n[inner]\ngap = 4.0\n") == Outer(length=3.0, inner=Inner(gap=4.0))
    bad = tmp_path / "bad.toml"
    bad.write_text("colour = 'red'\n")
    with pytest.raises(ValueError, match=rf"^{bad}: unknown key\(s\) colour in \[outer\] \(allowed: age, count,"):
        Outer.from_toml(bad)
    bad.write_text("length = -1\n")
    with pytest.raises(ValueError, match=rf"^{bad}: outer.length must be finite and > 0 m, got -1$"):
        Outer.from_toml(bad)
    bad.write_text("length = \n")
    with pytest.raises(ValueError, match=rf"^{bad}: not valid TOML"):
        Outer.from_toml(bad)
    assert not list(tmp_path.glob(".o.toml*"))  # the atomic write left no temporary file


def test_every_config_round_trips_through_toml(tmp_path):
    from sph.catalog import CatalogSettings, ImpactGeometry
    from sph.fragmentation import FragmentationConfig, Scene
    from sph.fragmentation.config import Numerics, Physics
    from sph.handoff import HandoffSettings
    from sph.pipeline import ImpactConfig, fast_reaccumulation

    frag = FragmentationConfig(scene=Scene(q_eff_ratio=1.0, n_target=2000, D_pb="10 km"),
                               physics=Physics(yield_criterion="drucker_prager"),
                               numerics=Numerics(av_alpha=2.0, damage_limit=1e-12), output_times=(1.0, 5.0), seed=3)
    assert FragmentationConfig.from_toml(frag.to_toml()) == frag
    cfg = ImpactConfig(fragmentation=frag, handoff=HandoffSettings(contact_rule="approaching"),
                       reaccumulation=fast_reaccumulation(contact_rule="approaching", ballistic_factor=math.inf),
                       catalog=CatalogSettings(v_cut="2 km/s", geometry=ImpactGeometry(direction=(0, 0, -1))))
    text = cfg.to_toml()
    assert "ballistic_factor = inf" in text and "[catalog.geometry]" in text
    assert ImpactConfig.from_toml(text) == cfg
    assert ImpactConfig.from_toml(ImpactConfig().to_toml()) == ImpactConfig()
    # a run directory written before tomli-w stored inf as a string: it still reads
    old = text.replace("ballistic_factor = inf", 'ballistic_factor = "inf"')
    assert ImpactConfig.from_toml(old) == cfg
    with pytest.raises(ValueError, match=r"<text>: unknown key\(s\) colour in \[handoff\]"):
        ImpactConfig.from_toml("[handoff]\ncolour = 1\n")
    with pytest.raises(ValueError, match=r"<text>: catalog.v_cut must be finite and > 0 m/s"):
        ImpactConfig.from_toml("[catalog]\nv_cut = 0\n")
