"""``modelDescription.xml`` of an FMI 2.0 co-simulation FMU (issue 27).

Built with :mod:`xml.etree.ElementTree`, which escapes every attribute value;
text that came from a file (the vehicle's name, a reference file's name, in
the description and the provenance) is also stripped of the characters XML
1.0 cannot hold (:func:`xml_text`), so the document always parses.
"""

from __future__ import annotations

import datetime
import json
import math
import re
import xml.etree.ElementTree as ET

from .. import __version__
from ..control.cosim import Block

#: Characters XML 1.0 cannot hold (C0 controls other than tab, newline, return; surrogates; U+FFFE/F).
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")
#: Log categories the FMU reports under (fmi2SetDebugLogging switches the non-error ones).
LOG_CATEGORIES = (("logStatusError", "errors: a call that returns fmi2Error says why"),)


def xml_text(text: str) -> str:
    """``text`` with every character XML 1.0 cannot hold written as ``\\xNN`` / ``\\uNNNN`` (escaping is ET's)."""
    return _NOT_XML.sub(lambda m: f"\\u{ord(m.group()):04x}", str(text))


def _number(v: float) -> str:
    if math.isinf(v):
        return "INF" if v > 0 else "-INF"
    return repr(float(v))


def _units(block: Block) -> ET.Element:
    defs = ET.Element("UnitDefinitions")
    for unit in sorted({v.unit for v in block.variables}):
        ET.SubElement(defs, "Unit", name=unit)
    return defs


def _variables(block: Block, refs: dict) -> ET.Element:
    mv = ET.Element("ModelVariables")
    for v in block.variables:
        attrs = {"name": v.name, "valueReference": str(refs[v.name]), "description": xml_text(v.description),
                 "causality": v.causality, "variability": v.variability}
        if v.causality == "output":
            attrs["initial"] = "calculated"
        elif v.causality == "parameter":
            attrs["initial"] = "exact"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        typed = {}
        if v.type == "Real":
            typed["unit"] = v.unit
        if v.start is not None:
            if v.type == "Real":
                typed["start"] = _number(v.start)
            elif v.type == "Integer":
                typed["start"] = str(int(v.start))
            else:
                typed["start"] = "true" if v.start else "false"
        ET.SubElement(sv, v.type, typed)
    return mv


def _structure(block: Block) -> ET.Element:
    ms = ET.Element("ModelStructure")
    outputs = [str(i + 1) for i, v in enumerate(block.variables) if v.causality == "output"]
    inputs = [str(i + 1) for i, v in enumerate(block.variables) if v.causality == "input"]
    # Direct feedthrough: the autopilot's outputs at t depend on its inputs at t, the plant's on none
    # (so a master sees no algebraic loop between them).
    depends = {"dependencies": " ".join(inputs), "dependenciesKind": " ".join(["dependent"] * len(inputs))} \
        if block.feedthrough else {"dependencies": ""}
    group = ET.SubElement(ms, "Outputs")
    for index in outputs:
        ET.SubElement(group, "Unknown", index=index, **depends)
    group = ET.SubElement(ms, "InitialUnknowns")
    for index in outputs:
        ET.SubElement(group, "Unknown", index=index)
    return ms


def model_description(block: Block, guid: str, refs: dict, when: datetime.datetime, provenance: dict,
                      source_files) -> str:
    """The XML text (UTF-8 declaration, two-space indent).

    Parameters
    ----------
    block : Block
    guid : str
    refs : dict
        Value reference by variable name.
    when : datetime.datetime
        generationDateAndTime.
    provenance : dict
        Its ``vehicle`` name and the law go into the description (escaped).
    source_files : sequence of str
        The ``.c`` files of ``sources/`` to compile.
    """
    stamp = when.astimezone(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": block.name, "guid": guid, "description": xml_text(block.description),
        "generationTool": f"auvdepth {__version__}", "generationDateAndTime": stamp,
        "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": block.name, "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "false", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    root.append(_units(block))
    cats = ET.SubElement(root, "LogCategories")
    for name, doc in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=doc)
    step = block.variable(block.step_variable).start
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stepSize=_number(step))
    annotations = ET.SubElement(root, "VendorAnnotations")
    tool = ET.SubElement(annotations, "Tool", name="auvdepth")
    ET.SubElement(tool, "Provenance", record=xml_text(json.dumps(provenance, sort_keys=True, separators=(",", ":"))))
    root.append(_variables(block, refs))
    root.append(_structure(block))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
