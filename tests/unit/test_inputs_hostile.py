"""Hostile input files: whatever a mixes CSV or a materials, size-distribution or fidelity
TOML file holds, loading it gives validated objects or one InputError line naming the file,
the problem and the fix, and never any other exception."""

import csv
import dataclasses
import io
import json
import math
import os
from pathlib import Path

import pytest
from hypothesis import assume, event, given, settings, strategies as st

from dem_orch.errors import InputError
from dem_orch.fidelity import Fidelity, load_presets, preset_notes
from dem_orch.mixes import (MIX_NAME, MIX_NAME_MAX, Material, Mix, SizeDistribution, load_mix,
                            load_materials, load_mixes, load_psd)
from dem_orch.paths import CASES

MIXES = (CASES / "mixes.csv").read_text()
HEADER, *ROWS = MIXES.splitlines()
B1 = next(r for r in ROWS if r.startswith("B1,"))
MATERIALS = (CASES / "materials.toml").read_text()
PSD = (CASES / "psd.toml").read_text()
FIDELITY = (CASES / "fidelity.toml").read_text()
LOADERS = {"materials": load_materials, "psd": load_psd, "fidelity": load_presets}
SHIPPED = {"materials": MATERIALS, "psd": PSD, "fidelity": FIDELITY}
PRESET_FIELDS = {f.name for f in dataclasses.fields(Fidelity)}

# No example database: the tests must not leave files behind in the working tree.
HYPOTHESIS = settings(deadline=None, database=None, max_examples=150)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """One directory for every example (Hypothesis refuses function-scoped fixtures)."""
    return tmp_path_factory.mktemp("hostile")


def _write(directory: Path, name: str, content: str | bytes) -> Path:
    path = directory / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


def _refused(call, *args) -> str:
    """The message of the InputError ``call(*args)`` raises, checked to be one line."""
    with pytest.raises(InputError) as info:
        call(*args)
    message = str(info.value)
    assert message and "\n" not in message and "\r" not in message, repr(message)
    return message


_CHECKS = ("not UTF-8", "NUL byte", "not valid TOML", "not readable as CSV", "empty",
           "no mixes", "missing column", "unknown column", "appears twice", "fields, the header",
           "without a mix name", "mix name", "again", "clashes", "unknown section",
           "unknown key", "no section", "is missing", "must be a table", "not a list",
           "no presets", "preset name", "not text", "not a number", "not finite", "too large",
           "out of range", "negative")


def _outcome(message: str | None) -> None:
    """Record in the statistics which check an example reached."""
    if message is None:
        event("loaded")
    else:
        event("refused: " + next((c for c in _CHECKS if c in message), "other"))


def _csv_with_name(name: str) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n", quoting=csv.QUOTE_ALL)
    writer.writerow(HEADER.split(","))
    writer.writerow([name, *B1.split(",")[1:]])
    return out.getvalue()


def _safe(name: str) -> bool:
    return bool(MIX_NAME.fullmatch(name)) and len(name) <= MIX_NAME_MAX


# --- the shipped files ---

def test_the_shipped_files_load():
    assert list(load_mixes()) == ["A1", "A2", "A3", "B1", "B2", "B3", "C1", "C2", "C3"]
    assert set(load_materials()) == {"glass", "steel"}
    assert load_psd().d_max == 0.010
    assert {"test", "default", "accurate", "real", "ci"} <= set(load_presets())
    assert set(preset_notes()) == set(load_presets())


def test_derived_fidelity_names_stay_valid():
    base = load_presets()["default"]
    for name in ("default+", "G1e+08", "dt0.15", "mesh0.01", "s2.5"):
        assert base.replace(name=name).name == name


# --- mix names ---

HOSTILE_NAMES = st.one_of(
    st.text(max_size=60),
    st.text(alphabet=st.sampled_from("aB9_-./\\ \t\n\r,\"'$;#~é…"), max_size=50),
    st.from_regex(MIX_NAME, fullmatch=True),
    st.text(min_size=35, max_size=400),
    st.sampled_from(["../../etc/passwd", "..", ".", "-rf", "B1\nshell rm -rf ~", "B1\rrun 1",
                     "a/b", "C:\\x", "B1 ", " B1", "$(id)", "B1;run", "Ä1", "٣", "x" * 41]),
)


@HYPOTHESIS
@given(name=HOSTILE_NAMES)
def test_a_mix_name_loads_only_when_safe(work, name):
    path = _write(work, "names.csv", _csv_with_name(name))
    expected = name.strip()
    if _safe(expected):
        assert list(load_mixes(path)) == [expected]
        _outcome(None)
    else:
        _outcome(_refused(load_mixes, path))


@HYPOTHESIS
@given(name=HOSTILE_NAMES)
def test_a_mix_object_takes_only_a_safe_name(name):
    values = dict(e_pw=0.25, e_pp=0.25, mu_r_pw=0.1, mu_r_pp=0.1, mu_s_pw=0.2, mu_s_pp=0.2,
                  gamma=0.37)
    if _safe(name):
        assert Mix(name=name, **values).name == name
    else:
        _refused(lambda: Mix(name=name, **values))


# --- random and mutated bytes ---

#: Short runs of the characters CSV and TOML syntax is made of.
SYNTAX = st.text(st.sampled_from("0123456789.eE+-,;\"'=[]# \n\rabcx_"), max_size=6)


def _mutated(original: str):
    """``original`` with a few random byte edits: near-valid files reach the deep checks."""
    data = original.encode()

    @st.composite
    def build(draw):
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            at = draw(st.integers(0, len(out)))
            chunk = draw(st.one_of(st.binary(max_size=6), SYNTAX.map(str.encode)))
            cut = draw(st.integers(0, 6))
            out[at:at + cut] = chunk
        return bytes(out)
    return build()


@HYPOTHESIS
@given(data=st.one_of(st.binary(max_size=2000), st.text(max_size=500).map(str.encode),
                     _mutated(MIXES)))
def test_any_bytes_as_a_mix_file(work, data):
    path = _write(work, "bytes.csv", data)
    try:
        mixes = load_mixes(path)
    except InputError as exc:
        assert "\n" not in str(exc)
        _outcome(str(exc))
        return
    _outcome(None)
    assert mixes and all(_safe(k) and isinstance(m, Mix) for k, m in mixes.items())


@HYPOTHESIS
@given(kind=st.sampled_from(sorted(LOADERS)),
       data=st.one_of(st.binary(max_size=2000), st.text(max_size=500).map(str.encode),
                      st.sampled_from(sorted(SHIPPED)).flatmap(lambda k: _mutated(SHIPPED[k]))))
def test_any_bytes_as_a_toml_file(work, kind, data):
    path = _write(work, f"bytes-{kind}.toml", data)
    try:
        loaded = LOADERS[kind](path)
    except InputError as exc:
        assert "\n" not in str(exc)
        _outcome(str(exc))
        return
    _outcome(None)
    if kind == "psd":
        assert isinstance(loaded, SizeDistribution)
    else:
        assert loaded and all(isinstance(v, (Material, Fidelity)) for v in loaded.values())


# --- TOML documents with keys the readers do not know ---

def _toml_string(text: str) -> str:
    # A JSON string is a TOML basic string, except that TOML also wants DEL escaped.
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


TOML_VALUES = st.one_of(st.integers(-10**6, 10**6), st.floats(), st.booleans(),
                        st.text(max_size=20))


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    return _toml_string(value)


def _document(kind: str) -> dict[str, dict[str, str]]:
    """The shipped file as {section: {key: TOML value text}}; "" is the top level."""
    sections = {"": {}}
    current = ""
    for line in SHIPPED[kind].splitlines():
        line = line.strip()
        if line.startswith("["):
            current = line.strip("[]")
            sections[current] = {}
        elif "=" in line and not line.startswith("#"):
            key, value = line.split("=", 1)
            sections[current][key.strip()] = value.strip()
    return sections


def _render(sections: dict[str, dict[str, str]]) -> str:
    lines = [f"{k} = {v}" for k, v in sections[""].items()]
    for name, items in sections.items():
        if name:
            lines += [f"[{name}]", *(f"{k} = {v}" for k, v in items.items())]
    return "\n".join(lines) + "\n"


@HYPOTHESIS
@given(kind=st.sampled_from(sorted(SHIPPED)), data=st.data(),
       key=st.text(min_size=1, max_size=30), value=TOML_VALUES)
def test_an_unknown_key_is_refused_by_name(work, kind, data, key, value):
    sections = _document(kind)
    where = data.draw(st.sampled_from(sorted(sections)), label="section")
    # "preset" at the top level of fidelity.toml is the one key that may be a table there.
    assume(key not in sections[where] and key not in sections and key != "preset")
    # A scene's override table may set any preset field it does not set yet, and note.
    assume(not (kind == "fidelity" and where.startswith(("preset.", "scene."))
                and key in {"note", *PRESET_FIELDS}))
    sections[where][_toml_string(key)] = _toml_value(value)
    message = _refused(LOADERS[kind], _write(work, f"extra-{kind}.toml", _render(sections)))
    assert "unknown" in message
    assert "allowed" in message


@HYPOTHESIS
@given(kind=st.sampled_from(sorted(SHIPPED)), data=st.data(),
       value=st.one_of(st.booleans(), st.text(max_size=10), st.just(math.inf),
                       st.just(-math.inf), st.just(math.nan)))
def test_a_number_of_the_wrong_type_is_refused_by_name(work, kind, data, value):
    sections = _document(kind)
    numeric = [(s, k) for s, items in sections.items() for k, v in items.items()
               if k != "note"]
    section, key = data.draw(st.sampled_from(numeric), label="key")
    if sections[section][key].startswith("["):      # a list: spoil one of its entries
        entries = sections[section][key].strip("[]").split(",")
        i = data.draw(st.integers(0, len(entries) - 1), label="entry")
        entries[i] = _toml_value(value)
        sections[section][key] = "[" + ", ".join(entries) + "]"
        key = f"{key}[{i}]"
    else:
        sections[section][key] = _toml_value(value)
    message = _refused(LOADERS[kind], _write(work, f"type-{kind}.toml", _render(sections)))
    assert key in message
    assert "not a number" in message or "not finite" in message


# --- explicit cases ---

def _mix_csv(old: str, new: str) -> str:
    assert old in MIXES
    return MIXES.replace(old, new, 1)


B1_E_PW = B1.split(",")[-7]
MIX_CASES = [
    ("newline in a name runs a deck command", _mix_csv(B1, '"B1\nshell touch pwned"' + B1[2:]),
     [":5:", "mix name 'B1\\nshell touch pwned' contains '\\n'", "use 1–40 letters"]),
    ("name climbs out of the output directory", _mix_csv(B1, "../../x" + B1[2:]),
     ["mix name '../../x' starts with '.'"]),
    ("name with a slash", _mix_csv(B1, "a/b" + B1[2:]), ["contains '/'"]),
    ("name with a space", _mix_csv(B1, "B 1" + B1[2:]), ["contains ' '"]),
    ("name read as an option", _mix_csv(B1, "-x" + B1[2:]), ["starts with '-'"]),
    ("very long name", _mix_csv(B1, "B" * 5000 + B1[2:]),
     ["is 5000 characters long, more than 40"]),
    ("duplicate name", _mix_csv(B1, B1 + "\n" + B1), [":6: mix B1 again (line 5)"]),
    ("names differing in case", _mix_csv(B1, B1 + "\nb1" + B1[2:]),
     ["mix b1 clashes with B1 (line 5)"]),
    ("missing column", _mix_csv(HEADER, HEADER.replace(",mu_r_pp", "")),
     [":1: missing column mu_r_pp; the header needs mix, e_pw"]),
    ("misspelt column", _mix_csv(HEADER, HEADER.replace("gamma_J_m2", "gamma")),
     ["missing column gamma_J_m2 and unknown column gamma"]),
    ("unknown column", _mix_csv(HEADER, HEADER + ",colour"), ["unknown column colour"]),
    ("column twice", _mix_csv(HEADER, HEADER + ",e_pw"), ["column e_pw appears twice"]),
    ("empty header cell", _mix_csv(HEADER, HEADER + ","), ["header column 18 is empty"]),
    ("not a number", _mix_csv(B1, B1.replace(B1_E_PW, "high", 1)),
     ["mix B1: column e_pw = 'high' is not a number"]),
    ("nan", _mix_csv(B1, B1.replace(B1_E_PW, "nan", 1)), ["column e_pw = 'nan' is not finite"]),
    ("empty cell", _mix_csv(B1, B1.replace(B1_E_PW, "", 1)),
     ["column e_pw = '' is not a number"]),
    ("negative proportion", _mix_csv(B1, B1.replace(",320,", ",-320,", 1)),
     ["column cement = -320.0 is negative"]),
    ("row of empty cells", _mix_csv(B1, B1 + "\n" + "," * 16), [":6: an empty row; delete it"]),
    ("short row", _mix_csv(B1, B1.rsplit(",", 1)[0]), [":5: 16 fields, the header has 17"]),
    ("long row", _mix_csv(B1, B1 + ",1"), ["18 fields, the header has 17"]),
    ("row without a name", _mix_csv(B1, B1[2:]), ["a row without a mix name"]),
    ("bad quoting", _mix_csv(B1, '"B1"x' + B1[2:]), [":5: not readable as CSV"]),
    ("header only", HEADER + "\n", ["no mixes under the header"]),
    ("empty file", "", ["empty; a mix file starts with a header line"]),
    ("restitution 1.3", _mix_csv(B1, B1.replace(B1_E_PW, "1.3", 1)),
     [":5: mix B1: e_pw = 1.3 is out of range; allowed: 0 < e < 1"]),
    ("restitution 1", _mix_csv(B1, B1.replace(B1_E_PW, "1", 1)),
     ["e_pw = 1.0 is out of range; allowed: 0 < e < 1"]),
    ("friction 11", _mix_csv(B1, B1.replace(B1.split(",")[-3], "11", 1)),
     ["mu_s_pw = 11.0 is out of range; allowed: 0 <= μ <= 10"]),
    ("Latin-1 bytes", _mix_csv(B1, "B1é" + B1[2:]).encode("latin-1"),
     ["mix file", "is not UTF-8 text (byte 0xe9 on line 5); save it with UTF-8 encoding"]),
    ("binary junk", b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", ["is not UTF-8 text (byte 0x89"]),
    ("NUL bytes", MIXES.replace("B2", "B\0", 1), ["holds a NUL byte on line 6"]),
]


@pytest.mark.parametrize("content, words", [c[1:] for c in MIX_CASES],
                         ids=[c[0] for c in MIX_CASES])
def test_a_bad_mix_file_is_refused_in_one_line(tmp_path, content, words):
    path = _write(tmp_path, "mixes.csv", content)
    message = _refused(load_mixes, path)
    assert message.startswith(str(path)) or message.startswith("mix file " + str(path))
    for w in words:
        assert w in message, (w, message)


def test_a_file_with_a_byte_order_mark_and_blank_lines_loads(tmp_path):
    path = _write(tmp_path, "mixes.csv", "\ufeff" + MIXES.replace("\n", "\n\n", 3))
    assert list(load_mixes(path)) == list(load_mixes())


def test_an_asked_for_name_is_shown_on_one_line():
    message = _refused(load_mix, "B1\nshell id" + "x" * 100)
    assert message.startswith("unknown mix 'B1\\nshell id") and "known mixes: A1" in message


def _toml(kind: str, old: str, new: str) -> str:
    assert old in SHIPPED[kind]
    return SHIPPED[kind].replace(old, new, 1)


TOML_CASES = [
    ("materials", _toml("materials", "[steel]", "[wood]\ndensity = 600.0\n[steel]"),
     ["unknown section wood; allowed sections: [glass], [steel]"]),
    ("materials", _toml("materials", "poisson = 0.25", "poisson = 0.25\ncolour = 1"),
     ["[glass] has unknown key colour; allowed: density, shear_modulus, poisson"]),
    ("materials", _toml("materials", "poisson = 0.25", "poisson = 0.25\n[glass.extra]\nx = 1"),
     ["[glass] has unknown section extra"]),
    ("materials", _toml("materials", "poisson = 0.25\n", ""), ["[glass] is missing poisson"]),
    ("materials", MATERIALS.split("[steel]")[0], ["no section [steel]"]),
    ("materials", _toml("materials", "density = 2530.0", 'density = "2530"'),
     ["[glass] density = '2530' is not a number; write a finite number"]),
    ("materials", _toml("materials", "density = 2530.0", "density = true"),
     ["[glass] density = True is not a number"]),
    ("materials", _toml("materials", "density = 2530.0", "density = nan"),
     ["[glass] density = nan is not finite"]),
    ("materials", _toml("materials", "density = 2530.0", "density = 1" + "0" * 400),
     ["[glass] density = 1000", "is too large"]),
    ("materials", _toml("materials", "poisson = 0.25", "poisson = 0.5"),
     ["material glass: poisson = 0.5 is out of range; allowed: 0 <= ν < 0.5"]),
    ("materials", _toml("materials", "density = 2530.0", "density = 2530000.0"),
     ["density = 2530000.0 is out of range; allowed: 0 < density <= 25000 kg/m³"]),
    ("psd", _toml("psd", "diameters =", "units = \"m\"\ndiameters ="),
     ["the top level has unknown key units; allowed: diameters, volume_fractions"]),
    ("psd", _toml("psd", "0.003,", "true,"), ["diameters[0] = True is not a number"]),
    ("psd", _toml("psd", "0.003,", "inf,"), ["diameters[0] = inf is not finite"]),
    ("psd", _toml("psd", "0.003,", "\"3 mm\","), ["diameters[0] = '3 mm' is not a number"]),
    ("psd", _toml("psd", "0.003,", "3.0,"),
     ["diameter = 3.0 is out of range; allowed: 1e-4 <= d <= 0.1 m"]),
    ("psd", "diameters = 0.005\nvolume_fractions = 1.0\n", ["diameters = 0.005 is not a list"]),
    ("psd", "diameters = [0.005]\n", ["the top level is missing volume_fractions"]),
    ("psd", "diameters = [0.005]\nvolume_fractions = [0.9]\n",
     ["sum of volume fractions = 0.9 is out of range; allowed: 1 ± 0.001"]),
    ("psd", "diameters = [0.005,\n", ["is not valid TOML: ", "fix the syntax there"]),
    ("fidelity", _toml("fidelity", "[preset.test]", "[engine]\nthreads = 2\n[preset.test]"),
     ["the top level has unknown section engine; allowed: preset"]),
    ("fidelity", _toml("fidelity", "mesh_size = 0.01", "mesh_size = 0.01\nthreads = 2"),
     ["[preset.test] has unknown key threads; allowed: size_scale, shear_modulus, "
      "dt_fraction, dump_interval, mesh_size, sector, note"]),
    ("fidelity", _toml("fidelity", "mesh_size = 0.01\n", ""), ["[preset.test] is missing "
                                                             "mesh_size"]),
    ("fidelity", _toml("fidelity", "size_scale = 2.0", 'size_scale = "2"'),
     ["[preset.test] size_scale = '2' is not a number"]),
    ("fidelity", _toml("fidelity", "dt_fraction = 0.45", "dt_fraction = true"),
     ["[preset.test] dt_fraction = True is not a number"]),
    ("fidelity", _toml("fidelity", "dt_fraction = 0.45", "dt_fraction = 1.3"),
     ["fidelity test: dt_fraction = 1.3 is out of range; allowed: 0 < dt_fraction <= 1"]),
    ("fidelity", _toml("fidelity", "mesh_size = 0.01", "mesh_size = 1e-5"),
     ["fidelity test: mesh_size = 1e-05 is out of range; allowed: 1e-3 <= mesh_size <= 0.1 m"]),
    ("fidelity", _toml("fidelity", "[preset.test]", '[preset."../x"]'),
     ["preset name '../x' is not allowed"]),
    ("fidelity", "[preset]\n", ["no presets; add a [preset.<name>] table"]),
    ("fidelity", _toml("fidelity", "[preset.test]", "[preset.test.deep]\na = 1\n[preset.test]"),
     ["[preset.test] has unknown section deep"]),
    ("fidelity", "a = [" * 20000, ["is not valid TOML"]),
    ("materials", ("# 20 °C\n" + MATERIALS).encode("latin-1"),
     ["materials file", "is not UTF-8 text (byte 0xb0 on line 1)"]),
]


@pytest.mark.parametrize("kind, content, words", TOML_CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(TOML_CASES)])
def test_a_bad_toml_file_is_refused_in_one_line(tmp_path, kind, content, words):
    path = _write(tmp_path, f"{kind}.toml", content)
    message = _refused(LOADERS[kind], path)
    assert str(path) in message
    for w in words:
        assert w in message, (w, message)


def test_a_note_must_be_text(tmp_path):
    path = _write(tmp_path, "f.toml", _toml("fidelity", f'note = "{preset_notes()["test"]}"',
                                            "note = 3"))
    assert "[preset.test] note = 3 is not text" in _refused(load_presets, path)


@pytest.mark.parametrize("loader", [load_mixes, *LOADERS.values()])
def test_a_missing_file_a_directory_and_a_fifo_are_refused(tmp_path, loader):
    assert "no such file; check the path" in _refused(loader, tmp_path / "nowhere")
    assert "it is a directory; give the path of the file itself" in _refused(loader, tmp_path)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert "not a regular file" in _refused(loader, fifo)


def test_an_unreadable_file_is_refused(tmp_path, monkeypatch):
    path = _write(tmp_path, "mixes.csv", MIXES)

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))
    # Simulated: a chmod 000 file is still readable to root, which CI may run as.
    monkeypatch.setattr(Path, "read_bytes", denied)
    assert (f"cannot read mix file {path}: permission denied; make it readable "
            f"(chmod u+r {path})") == _refused(load_mixes, path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a file whatever its mode")
def test_an_unreadable_file_is_refused_for_real(tmp_path):
    path = _write(tmp_path, "mixes.csv", MIXES)
    path.chmod(0)
    assert "permission denied" in _refused(load_mixes, path)


def test_a_huge_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "wb") as fh:
        fh.truncate(5 * 1024 * 1024)
    assert "more than the 4 MiB an input file may have" in _refused(load_mixes, path)


@pytest.mark.parametrize("value", [True, "0.3", math.nan, math.inf, 10 ** 400, None])
def test_objects_refuse_values_that_are_not_numbers(value):
    assert "is not a finite number" in _refused(lambda: Material("glass", value, 1e9, 0.2))
    assert "is not a finite number" in _refused(
        lambda: Mix("B1", value, 0.25, 0.1, 0.1, 0.2, 0.2, 0.37))
    assert "is not a finite number" in _refused(lambda: Fidelity("x", value, 1e7, 0.3, 0.05))
    assert "is not a finite number" in _refused(lambda: SizeDistribution((value,), (1.0,)))


@pytest.mark.parametrize("name", ["a b", "../x", ".hidden", "x/y", "a\nb", "", "x" * 61, 3])
def test_a_fidelity_name_must_be_a_safe_directory_name(name):
    assert "is not a safe directory name" in _refused(lambda: Fidelity(name, 2.0, 1e7, 0.3, 0.05))
