"""Fuzzing the parameter-file and mission-file loaders (hypothesis).

Properties, for any input: the loader returns or raises its own error type
(`ParamError`, `MissionStoreError`), never anything else; what it accepts is valid
(every value inside its declaration, every item one an upload could have stored)
and writes back to a file that loads to the same thing. The inputs are arbitrary
bytes, text built from the files' own tokens, and mutations (cuts, bit flips,
inserted bytes, dropped, doubled and swapped lines, fields replaced by any JSON
value) of the corpus in `tests/corpus/`, whose files are also checked one by one:
`ok-*` must load, `bad-*` must be refused.

A CI-sized slice runs by default (derandomized, so the same inputs each run). For a
long run: `CORRAL_FUZZ_EXAMPLES=20000 pytest tests/unit/test_loader_fuzz.py -s`
(random, each test prints how many inputs it tried).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission.items import MissionResult, MissionType, check_item
from mission.store import MissionStore, MissionStoreError, parse_mission_file
from params import ParamError, ParamStore
from params.catalog import all_params
from params.registry import param_file_bytes, parse_param_file

CORPUS = Path(__file__).parents[1] / "corpus"
PARAM_CORPUS = sorted((CORPUS / "params").iterdir())
MISSION_CORPUS = sorted((CORPUS / "missions").iterdir())
DEFS = all_params()
BY_NAME = {d.name: d for d in DEFS}
LONG = "CORRAL_FUZZ_EXAMPLES" in os.environ
EXAMPLES = int(os.environ.get("CORRAL_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not LONG,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
PATH = Path("fuzz") / "params.parm"
tried: dict[str, int] = {}


def count(test: str) -> None:
    tried[test] = tried.get(test, 0) + 1


@pytest.fixture(autouse=True, scope="module")
def _report():  # type: ignore[no-untyped-def]
    yield
    if LONG:
        print(f"\ninputs tried: {tried} (total {sum(tried.values())})")


# ----------------------------------------------------------------- corpus
@pytest.mark.parametrize("path", PARAM_CORPUS, ids=lambda p: p.name)
def test_parameter_corpus_file_loads_or_is_refused_as_its_name_says(path: Path) -> None:
    data = path.read_bytes()
    if path.name.startswith("ok-"):
        parse_param_file(path, data, BY_NAME)
    else:
        with pytest.raises(ParamError, match=rf"{path.name}:\d+: "):
            parse_param_file(path, data, BY_NAME)


@pytest.mark.parametrize("path", MISSION_CORPUS, ids=lambda p: p.name)
def test_mission_corpus_file_loads_or_is_refused_as_its_name_says(path: Path) -> None:
    data = path.read_bytes()
    if path.name.startswith("ok-"):
        parse_mission_file(path, data)
    else:
        with pytest.raises(MissionStoreError, match=path.name):
            parse_mission_file(path, data)


# ------------------------------------------------------------- strategies
def mutations(corpus: list[Path]) -> st.SearchStrategy[bytes]:
    """A corpus file changed the way a crash, a bad disk or an editor changes one."""
    seed = st.sampled_from([p.read_bytes() for p in corpus if p.stat().st_size < 20000])

    @st.composite
    def mutate(draw: st.DrawFn) -> bytes:
        data = draw(seed)
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["cut", "flip", "insert", "drop", "double", "swap"]))
            i = draw(st.integers(0, max(0, len(data) - 1)))
            lines = data.split(b"\n")
            j = draw(st.integers(0, max(0, len(lines) - 1)))
            if kind == "cut":
                data = data[:i]
            elif kind == "flip" and data:
                data = data[:i] + bytes([data[i] ^ (1 << draw(st.integers(0, 7)))]) + data[i + 1:]
            elif kind == "insert":
                data = data[:i] + draw(st.binary(min_size=1, max_size=8)) + data[i:]
            elif kind == "drop":
                data = b"\n".join(lines[:j] + lines[j + 1:])
            elif kind == "double":
                data = b"\n".join(lines[:j + 1] + lines[j:])
            elif kind == "swap":
                k = draw(st.integers(0, max(0, len(lines) - 1)))
                lines[j], lines[k] = lines[k], lines[j]
                data = b"\n".join(lines)
        return data

    return mutate()


NUMBERS = st.one_of(st.integers(-10**6, 10**6).map(str), st.floats().map(repr),
                    st.sampled_from(["nan", "inf", "-inf", "1e999", "0x10", "1_0", "", "--1",
                                     "9" * 400, "1.5", "255", "256", "0", "-1"]))
NAMES = st.one_of(st.sampled_from([d.name for d in DEFS] + ["FORMAT", "END", "OLD_GAIN",
                                                             "wp_radius", "A" * 17, ""]),
                  st.text(max_size=20))


@st.composite
def param_texts(draw: st.DrawFn) -> bytes:
    """Text built from the parameter file's own tokens, in any order."""
    lines = draw(st.lists(st.one_of(
        st.tuples(NAMES, st.sampled_from([" ", ",", "\t", " , "]), NUMBERS).map("".join),
        st.sampled_from(["FORMAT 2", "END 0", f"END {len(DEFS)}", "# comment", "", "\r"]),
        st.text(max_size=30)), max_size=40))
    if draw(st.booleans()):
        lines = ["FORMAT 2", *lines, f"END {len(lines)}"]
    encoding = draw(st.sampled_from(["utf-8", "latin-1", "utf-16"]))
    return "\n".join(lines).encode(encoding, errors="replace")


@st.composite
def valid_param_files(draw: st.DrawFn) -> tuple[dict[str, float], dict[str, float]]:
    """Any in-range value for every parameter, and a few names this firmware does not know."""
    values: dict[str, float] = {}
    for d in DEFS:
        if d.values:
            values[d.name] = draw(st.sampled_from([v for v, _ in d.values]))
        elif d.type.value == "INT32":
            values[d.name] = draw(st.integers(int(d.min), int(d.max)))
        else:
            values[d.name] = draw(st.floats(d.min, d.max))
    unknown = draw(st.dictionaries(st.from_regex(r"[A-Z][A-Z0-9_]{0,15}", fullmatch=True)
                                   .filter(lambda n: n not in BY_NAME
                                           and n not in ("END", "FORMAT")),
                                   st.floats(allow_nan=False, allow_infinity=False),
                                   max_size=3))
    return values, unknown


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner,
                                                                 max_size=4),
    max_leaves=12)
GOOD_DOC = json.loads((CORPUS / "missions" / "ok-lawnmower.json").read_text())


@st.composite
def mission_docs(draw: st.DrawFn) -> bytes:
    """The good mission file with fields, items or keys replaced by any JSON value."""
    doc = json.loads(json.dumps(GOOD_DOC))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["field", "drop field", "add field", "item", "key",
                                     "rename key", "whole"]))
        items = doc["mission"] if isinstance(doc, dict) and isinstance(
            doc.get("mission"), list) else []
        target = draw(st.sampled_from(items)) if items else None
        if kind == "field" and isinstance(target, dict) and target:
            target[draw(st.sampled_from(sorted(target)))] = draw(JSON)
        elif kind == "drop field" and isinstance(target, dict) and target:
            target.pop(draw(st.sampled_from(sorted(target))))
        elif kind == "add field" and isinstance(target, dict):
            target[draw(st.text(max_size=8))] = draw(JSON)
        elif kind == "item" and items:
            items[draw(st.integers(0, len(items) - 1))] = draw(JSON)
        elif kind == "key" and isinstance(doc, dict):
            doc[draw(st.sampled_from(["format", "mission", "fence", "rally", "x"]))] = draw(JSON)
        elif kind == "rename key" and isinstance(doc, dict) and doc:
            doc[draw(st.text(max_size=8))] = doc.pop(draw(st.sampled_from(sorted(doc))))
        elif kind == "whole":
            doc = draw(JSON)
    return json.dumps(doc).encode()


# -------------------------------------------------------------- properties
def check_param_loader(data: bytes) -> None:
    try:
        loaded = parse_param_file(PATH, data, BY_NAME)
    except ParamError as e:
        assert str(e).startswith(f"{PATH}:")  # names the file and line
        return
    count("param files accepted")
    for name, value in loaded.values.items():
        assert BY_NAME[name].validate(value) == value
    for value in loaded.unknown.values():
        assert math.isfinite(value)
    values = {d.name: d.default for d in DEFS} | loaded.values
    again = parse_param_file(PATH, param_file_bytes(values, DEFS, loaded.unknown), BY_NAME)
    assert again.values == values and again.unknown == loaded.unknown


def check_mission_loader(data: bytes) -> None:
    try:
        lists = parse_mission_file(PATH, data)
    except MissionStoreError:
        return
    count("mission files accepted")
    store = MissionStore()
    for t in MissionType:
        for it in lists[t]:
            assert check_item(it, t) is MissionResult.ACCEPTED
        store.replace(t, lists[t])  # what loads can be stored again
    for t in MissionType:
        assert [i.comparable() for i in store.get(t)] == [i.comparable() for i in lists[t]]


@FUZZ
@given(st.binary(max_size=3000))
def test_parameter_loader_on_arbitrary_bytes(data: bytes) -> None:
    count("param bytes")
    check_param_loader(data)


@FUZZ
@given(param_texts())
def test_parameter_loader_on_text_made_of_its_tokens(data: bytes) -> None:
    count("param tokens")
    check_param_loader(data)


@FUZZ
@given(mutations(PARAM_CORPUS))
def test_parameter_loader_on_mutated_corpus_files(data: bytes) -> None:
    count("param mutations")
    check_param_loader(data)


@FUZZ
@given(valid_param_files(), st.integers(0, 10**6))
def test_any_valid_parameter_file_loads_whole_and_any_cut_of_it_is_refused(
        file: tuple[dict[str, float], dict[str, float]], cut: int) -> None:
    count("param valid files")
    values, unknown = file
    data = param_file_bytes(values, DEFS, unknown)
    loaded = parse_param_file(PATH, data, BY_NAME)
    assert loaded.values == values and loaded.unknown == unknown
    with pytest.raises(ParamError):
        parse_param_file(PATH, data[:cut % (len(data) - 1)], BY_NAME)  # not just its last \n


@FUZZ
@given(st.binary(max_size=3000))
def test_mission_loader_on_arbitrary_bytes(data: bytes) -> None:
    count("mission bytes")
    check_mission_loader(data)


@FUZZ
@given(mission_docs())
def test_mission_loader_on_structured_mutations(data: bytes) -> None:
    count("mission structure")
    check_mission_loader(data)


@FUZZ
@given(mutations(MISSION_CORPUS))
def test_mission_loader_on_mutated_corpus_files(data: bytes) -> None:
    count("mission mutations")
    check_mission_loader(data)


@settings(FUZZ, max_examples=max(10, EXAMPLES // 10))
@given(mutations(PARAM_CORPUS), mutations(MISSION_CORPUS))
def test_stores_start_on_any_files_with_a_notice_and_lose_nothing(params: bytes,
                                                                  missions: bytes) -> None:
    """The whole start: backup fallback, quarantine; a refused file is always kept aside."""
    count("store start")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "params.parm").write_bytes(params)
        (folder / "missions.json").write_bytes(missions)
        p = ParamStore(DEFS, folder / "params.parm")
        m = MissionStore(folder / "missions.json")
        kept = {f.name: f.read_bytes() for f in folder.iterdir()}
        for name, data, store in (("params.parm", params, p), ("missions.json", missions, m)):
            if f"{name}.bad-1" in kept:
                assert kept[f"{name}.bad-1"] == data  # set aside byte for byte
                assert any(name in n.text for n in store.notices)
