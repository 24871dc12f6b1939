"""SSP 1.0 parameter sets (.ssv): write, read, and validate against the schema fmpy ships."""

import math
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy.ssp
from lxml import etree

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SCHEMA_DIR = Path(fmpy.ssp.__file__).parent / "schema"

Value = float | int | bool | str


class SsvError(ValueError):
    pass


def _schema() -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "SystemStructureParameterValues.xsd")))


def validate(path: Path) -> None:
    """Raise SsvError naming the file, line and reason if `path` breaks the SSV schema."""
    try:
        document = etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        raise SsvError(f"{path}: malformed XML: {exc}") from None
    schema = _schema()
    if not schema.validate(document):
        error = schema.error_log.last_error
        raise SsvError(f"{path}:{error.line}: {error.message}")


def write(path: Path, name: str, parameters: dict[str, Value], description: str = "") -> None:
    """Write a parameter set; Real values keep all 17 significant digits."""
    ET.register_namespace("ssv", SSV_NS)
    root = ET.Element(f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": name})
    if description:
        root.set("description", description)
    params = ET.SubElement(root, f"{{{SSV_NS}}}Parameters")
    for key, value in parameters.items():
        element = ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": key})
        if isinstance(value, bool):
            ET.SubElement(element, f"{{{SSV_NS}}}Boolean", {"value": str(value).lower()})
        elif isinstance(value, int):
            ET.SubElement(element, f"{{{SSV_NS}}}Integer", {"value": str(value)})
        elif isinstance(value, str):
            ET.SubElement(element, f"{{{SSV_NS}}}String", {"value": value})
        else:
            if not math.isfinite(value):
                raise SsvError(f"{path}: parameter {key} = {value!r} is not finite")
            ET.SubElement(element, f"{{{SSV_NS}}}Real", {"value": repr(float(value))})
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    validate(path)


def read(path: Path) -> dict[str, Value]:
    """The parameters of a (schema-valid) parameter set, in file order."""
    path = Path(path)
    validate(path)
    values: dict[str, Value] = {}
    for element in ET.parse(path).getroot().iter(f"{{{SSV_NS}}}Parameter"):
        typed = element[0]
        kind = typed.tag.split("}")[1]
        text = typed.get("value")
        if kind == "Real":
            values[element.get("name")] = float(text)
        elif kind in ("Integer", "Enumeration"):
            values[element.get("name")] = int(text)
        elif kind == "Boolean":
            values[element.get("name")] = text.strip() in ("true", "1")
        else:
            values[element.get("name")] = text
    return values
