"""The account of each model ships inside its packaged FMU and stands on its own.

``modelDescription/documentation/model.md`` (CombiningGear, SpurGearPair) and
``modelDescription/<Name>/documentation/model.md`` (the partners Motor, Load, Shaft) are copied
by the packager into their FMUs as ``documentation/model.md`` and linked from the generated
``documentation/index.html``. These tests check that the packaged copy is the repository's file
byte for byte, that the gear's names the paper the model follows and cites nothing outside the
repository, that every parameter and input a user can set appears in it under its FMI name
(for a partner: every variable), and that a partner's index lists its own variables.
"""

from __future__ import annotations

import pathlib
import re
import zipfile

import pytest
from fmpy import read_model_description

from gearfmu import fmu_path

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOCUMENT = ROOT / "modelDescription" / "documentation" / "model.md"
FMUS = {
    "CombiningGear": fmu_path(),
    "SpurGearPair": ROOT / "target" / "fmu" / "SpurGearPair.fmu",
}

#: The paper the model follows, as the document must name it.
PAPER_TITLE = ("Bifurcation Observation of Combining Spiral Gear Transmission Based on "
               "Parameter Domain Structure Analysis")
PAPER_AUTHORS = ("Lin", "Wang", "Dowell", "Dong")


@pytest.fixture(scope="module", params=sorted(FMUS))
def packaged(request):
    path = FMUS[request.param]
    if not path.is_file():
        pytest.fail(f"{path} not found: run ./scripts/package first", pytrace=False)
    return request.param, path


def test_every_fmu_carries_the_model_document_unchanged(packaged):
    _, path = packaged
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        assert "documentation/model.md" in names, names
        assert "documentation/index.html" in names, names
        assert z.read("documentation/model.md") == DOCUMENT.read_bytes()
        index = z.read("documentation/index.html").decode("utf-8")
    # The FMI entry point of the documentation leads to it.
    assert 'href="model.md"' in index


def test_the_document_names_its_paper_and_cites_only_the_repository():
    text = DOCUMENT.read_text(encoding="utf-8")
    flat = " ".join(text.split())
    assert PAPER_TITLE in flat
    for author in PAPER_AUTHORS:
        assert author in flat, author
    # Files outside the repository that an earlier draft of the model lived in.
    for outside in ("MODEL.md", "paper.txt", "../shared"):
        assert outside not in text, outside
    # Every section the source code refers to as "model.md §N" exists.
    sections = {int(n) for n in re.findall(r"^## (\d+)\.", text, flags=re.M)}
    assert set(range(1, 15)) <= sections, sorted(sections)


def test_every_settable_variable_is_documented_under_its_fmi_name(packaged):
    _, path = packaged
    text = DOCUMENT.read_text(encoding="utf-8")
    documented = set(re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", text))
    md = read_model_description(str(path))
    settable = [v.name for v in md.modelVariables
                if v.causality in ("parameter", "input") and "[" not in v.name]
    assert settable, "no parameters found"
    missing = [n for n in settable if n not in documented]
    assert not missing, f"parameters or inputs of {md.modelName} missing from model.md: {missing}"


# ------------------------------------------------------------------------------------------------
# The drivetrain partners: each FMU documents its own model
# ------------------------------------------------------------------------------------------------

PARTNERS = ("Motor", "Load", "Shaft")


@pytest.fixture(scope="module", params=PARTNERS)
def partner(request):
    name = request.param
    path = ROOT / "target" / "fmu" / f"{name}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} not found: run ./scripts/package first", pytrace=False)
    return name, path, ROOT / "modelDescription" / name / "documentation" / "model.md"


def test_every_partner_fmu_carries_its_own_document(partner):
    name, path, document = partner
    with zipfile.ZipFile(path) as z:
        packaged = z.read("documentation/model.md")
        index = z.read("documentation/index.html").decode("utf-8")
    assert packaged == document.read_bytes()
    text = packaged.decode("utf-8")
    assert text.startswith(f"# {name} — "), text[:80]
    # Not the gear's account.
    assert PAPER_TITLE not in " ".join(text.split())
    assert packaged != DOCUMENT.read_bytes()
    assert 'href="model.md"' in index and f"<h1>{name}</h1>" in index


def test_every_partner_variable_is_documented_and_in_its_index(partner):
    name, path, document = partner
    text = document.read_text(encoding="utf-8")
    documented = set(re.findall(r"`([A-Za-z_][A-Za-z0-9_]*|der\([A-Za-z0-9_]+\))`", text))
    md = read_model_description(str(path))
    assert md.modelName == name
    names = [v.name for v in md.modelVariables]
    missing = [n for n in names if n not in documented]
    assert not missing, f"variables of {name} missing from its model.md: {missing}"
    with zipfile.ZipFile(path) as z:
        index = z.read("documentation/index.html").decode("utf-8")
    # The index's variable table is rendered from the model's own table, row by row.
    rows = re.findall(r'<tr><td class="n">([^<]+)</td><td>(\d+)</td>', index)
    assert rows == [(v.name, str(v.valueReference)) for v in md.modelVariables], rows
