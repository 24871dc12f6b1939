"""SSP 1.0 system descriptions: the in-memory system, writing SSD XML, and parsing it back
with schema validation and errors that name the file, line, element and reason.

Conventions of this project's SSDs (all standard SSP 1.0; tools may ignore annotations):
- every component lists the connectors of the FMU variables it exposes (the inputs a
  connection drives, outputs, and the parameters its binding sets) and has one
  component-level parameter binding with inline values, the form libcosim applies; every
  component's inline parameter set bears the system's name, so a master that applies one
  named set across all components (ecos: `init(parameter_set=<system name>)`) gets them all;
- `ssd:DefaultExperiment` gives start and stop time and carries two annotations: the Open
  Simulation Platform's (`osp:FixedStepAlgorithm baseStepSize numWorkerThreads="0"`, read by
  libcosim, which then steps the FMUs in its calling thread) and ours
  (`sma:Master` with the algorithm, step and component order of harness.master.algorithm);
- load variants and other overrides are parameter sets bound at system level, whose names
  are `component.parameter`.
"""

from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from harness.ssp import ssv

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": ssv.SSV_NS,
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "sma": "https://github.com/sma-cosim/ssp-annotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
SMA_ANNOTATION = "org.sma-cosim.master"
FMU_TYPE = "application/x-fmu-sharedlibrary"
TYPES = ("Real", "Integer", "Boolean", "String")


class SspError(ValueError):
    """A problem in an SSP file: `where` names the file (and line or element)."""

    def __init__(self, where: str, reason: str) -> None:
        super().__init__(f"{where}: {reason}")
        self.where = where
        self.reason = reason


@dataclass
class Connector:
    name: str
    kind: str  # input | output | parameter | calculatedParameter | inout
    type: str = "Real"
    unit: str | None = None


@dataclass
class Component:
    name: str
    source: str  # e.g. resources/PI.fmu, relative to the SSD
    connectors: list[Connector] = field(default_factory=list)
    parameters: dict[str, ssv.Value] = field(default_factory=dict)  # inline binding
    parameter_sources: list[str] = field(default_factory=list)  # bound .ssv files
    description: str = ""

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0

    def label(self) -> str:
        return (
            f"{self.start_element}.{self.start_connector} -> "
            f"{self.end_element}.{self.end_connector}"
        )


@dataclass
class System:
    name: str
    description: str
    components: list[Component]
    connections: list[Connection]
    stop_time: float
    start_time: float = 0.0
    step_size: float = 0.01
    algorithm: str = "gauss-seidel"
    order: list[str] | None = None
    parameter_sources: list[str] = field(default_factory=list)  # system-level .ssv files

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)


# --- writing ---------------------------------------------------------------------------


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _parameter_set(parent, name: str, values: dict[str, ssv.Value]) -> None:
    pset = etree.SubElement(parent, _q("ssv", "ParameterSet"), version="1.0", name=name)
    params = etree.SubElement(pset, _q("ssv", "Parameters"))
    for key, value in values.items():
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=key)
        kind = (
            "Boolean"
            if isinstance(value, bool)
            else "Integer"
            if isinstance(value, int)
            else "String"
            if isinstance(value, str)
            else "Real"
        )
        text = (
            str(value).lower()
            if kind == "Boolean"
            else repr(float(value))
            if kind == "Real"
            else str(value)
        )
        etree.SubElement(p, _q("ssv", kind), value=text)


def to_xml(system: System) -> bytes:
    # osp is declared here, not on osp:Algorithm: libcosim reads every child of osp:Algorithm
    # as an algorithm and takes a namespace declaration there for one ("Unknown algorithm")
    nsmap = {k: NS[k] for k in ("ssd", "ssc", "ssv", "osp")}
    root = etree.Element(
        _q("ssd", "SystemStructureDescription"),
        nsmap=nsmap,
        version="1.0",
        name=system.name,
        generationTool="sma-cosim",
    )
    sys_el = etree.SubElement(
        root, _q("ssd", "System"), name=system.name, description=system.description
    )
    if system.parameter_sources:
        bindings = etree.SubElement(sys_el, _q("ssd", "ParameterBindings"))
        for source in system.parameter_sources:
            etree.SubElement(bindings, _q("ssd", "ParameterBinding"), source=source)
    elements = etree.SubElement(sys_el, _q("ssd", "Elements"))
    for comp in system.components:
        attrs = {"name": comp.name, "type": FMU_TYPE, "source": comp.source}
        if comp.description:
            attrs["description"] = comp.description
        el = etree.SubElement(elements, _q("ssd", "Component"), **attrs)
        connectors = etree.SubElement(el, _q("ssd", "Connectors"))
        for c in comp.connectors:
            cel = etree.SubElement(connectors, _q("ssd", "Connector"), name=c.name, kind=c.kind)
            type_el = etree.SubElement(cel, _q("ssc", c.type))
            if c.unit and c.type == "Real":
                type_el.set("unit", c.unit)
        if comp.parameters or comp.parameter_sources:
            bindings = etree.SubElement(el, _q("ssd", "ParameterBindings"))
            if comp.parameters:
                binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
                values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
                _parameter_set(values, system.name, comp.parameters)
            for source in comp.parameter_sources:
                etree.SubElement(bindings, _q("ssd", "ParameterBinding"), source=source)
    connections = etree.SubElement(sys_el, _q("ssd", "Connections"))
    for c in system.connections:
        cel = etree.SubElement(
            connections,
            _q("ssd", "Connection"),
            startElement=c.start_element,
            startConnector=c.start_connector,
            endElement=c.end_element,
            endConnector=c.end_connector,
        )
        if c.factor != 1.0 or c.offset != 0.0:
            etree.SubElement(
                cel, _q("ssc", "LinearTransformation"), factor=repr(c.factor), offset=repr(c.offset)
            )
    units = sorted(
        {
            c.unit
            for comp in system.components
            for c in comp.connectors
            if c.unit and c.type == "Real"
        }
    )
    if units:
        from fmus._runtime.units import base_unit_attributes

        units_el = etree.SubElement(root, _q("ssd", "Units"))
        for unit in units:
            u = etree.SubElement(units_el, _q("ssc", "Unit"), name=unit)
            etree.SubElement(u, _q("ssc", "BaseUnit"), **base_unit_attributes(unit))
    experiment = etree.SubElement(
        root,
        _q("ssd", "DefaultExperiment"),
        startTime=repr(system.start_time),
        stopTime=repr(system.stop_time),
    )
    annotations = etree.SubElement(experiment, _q("ssd", "Annotations"))
    osp = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
    algorithm = etree.SubElement(osp, f"{{{NS['osp']}}}Algorithm")
    # numWorkerThreads 0: libcosim steps the FMUs in the calling thread. Ours share one
    # Python interpreter, so its worker threads could only hand the GIL to one another
    etree.SubElement(
        algorithm,
        f"{{{NS['osp']}}}FixedStepAlgorithm",
        baseStepSize=repr(system.step_size),
        numWorkerThreads="0",
    )
    ours = etree.SubElement(annotations, _q("ssc", "Annotation"), type=SMA_ANNOTATION)
    master = etree.SubElement(
        ours,
        f"{{{NS['sma']}}}Master",
        nsmap={"sma": NS["sma"]},
        algorithm=system.algorithm,
        stepSize=repr(system.step_size),
    )
    if system.order:
        master.set("order", ",".join(system.order))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


# --- parsing ---------------------------------------------------------------------------

_SCHEMA: etree.XMLSchema | None = None


def _schema() -> etree.XMLSchema:
    global _SCHEMA
    if _SCHEMA is None:
        _SCHEMA = etree.XMLSchema(
            etree.parse(str(ssv.SCHEMA_DIR / "SystemStructureDescription.xsd"))
        )
    return _SCHEMA


def _where(name: str, element) -> str:
    return f"{name}:{element.sourceline}"


def _float(name: str, element, attribute: str, default: float | None = None) -> float:
    text = element.get(attribute)
    if text is None:
        if default is None:
            raise SspError(_where(name, element), f"missing attribute {attribute}")
        return default
    try:
        return float(text)
    except ValueError:
        raise SspError(_where(name, element), f"{attribute}={text!r} is not a number") from None


def parse(data: bytes, name: str) -> System:
    """Parse and validate an SSD; `name` is how errors refer to the file."""
    try:
        root = etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise SspError(name, f"malformed XML: {exc}") from None
    schema = _schema()
    if not schema.validate(root):
        error = schema.error_log.last_error
        raise SspError(f"{name}:{error.line}", f"not valid SSP 1.0: {error.message}")
    sys_el = root.find("ssd:System", NS)
    components = []
    for el in sys_el.findall("ssd:Elements/*", NS):
        tag = etree.QName(el).localname
        if tag != "Component":
            raise SspError(
                _where(name, el),
                f"element <{tag}> is not supported (only FMU components in one flat system)",
            )
        if el.get("type", FMU_TYPE) != FMU_TYPE:
            raise SspError(
                _where(name, el),
                f"component {el.get('name')}: type {el.get('type')!r} is not an FMU",
            )
        if any(c.name == el.get("name") for c in components):  # issue 16: not "unknown"
            raise SspError(_where(name, el), f"component name {el.get('name')!r} is used twice")
        comp = Component(el.get("name"), el.get("source"), description=el.get("description", ""))
        for cel in el.findall("ssd:Connectors/ssd:Connector", NS):
            typed = next((c for c in cel if etree.QName(c).localname in TYPES), None)
            kind = etree.QName(typed).localname if typed is not None else "Real"
            comp.connectors.append(
                Connector(
                    cel.get("name"),
                    cel.get("kind"),
                    kind,
                    typed.get("unit") if typed is not None else None,
                )
            )
        for binding in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if binding.get("source"):
                comp.parameter_sources.append(binding.get("source"))
            for p in binding.findall(
                "ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS
            ):
                comp.parameters[p.get("name")] = _parameter_value(name, p)
        components.append(comp)
    connections = []
    for cel in sys_el.findall("ssd:Connections/ssd:Connection", NS):
        lt = cel.find("ssc:LinearTransformation", NS)
        if (
            cel.find("ssc:MapTransformation", NS) is not None
            or cel.find("ssc:BooleanMappingTransformation", NS) is not None
        ):
            raise SspError(_where(name, cel), "only linear transformations are supported")
        connections.append(
            Connection(
                cel.get("startElement", ""),
                cel.get("startConnector"),
                cel.get("endElement", ""),
                cel.get("endConnector"),
                _float(name, lt, "factor", 1.0) if lt is not None else 1.0,
                _float(name, lt, "offset", 0.0) if lt is not None else 0.0,
            )
        )
    system_sources = [
        b.get("source")
        for b in sys_el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        if b.get("source")
    ]
    experiment = root.find("ssd:DefaultExperiment", NS)
    start = _float(name, experiment, "startTime", 0.0) if experiment is not None else 0.0
    if experiment is None or experiment.get("stopTime") is None:
        raise SspError(name, "DefaultExperiment with a stopTime is required")
    stop = _float(name, experiment, "stopTime")
    step, algorithm, order = 0.01, "gauss-seidel", None
    for annotation in experiment.findall("ssd:Annotations/ssc:Annotation", NS):
        if annotation.get("type") == OSP_ANNOTATION:
            fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
            if fixed is not None:
                step = _float(name, fixed, "baseStepSize")
        elif annotation.get("type") == SMA_ANNOTATION:
            master = annotation.find("sma:Master", NS)
            if master is not None:
                algorithm = master.get("algorithm", algorithm)
                step = _float(name, master, "stepSize", step)
                if master.get("order"):
                    order = [s.strip() for s in master.get("order").split(",")]
    return System(
        sys_el.get("name"),
        sys_el.get("description", ""),
        components,
        connections,
        stop,
        start,
        step,
        algorithm,
        order,
        system_sources,
    )


def _parameter_value(name: str, element) -> ssv.Value:
    typed = element[0]
    kind, text = etree.QName(typed).localname, typed.get("value")
    try:
        if kind == "Real":
            return float(text)
        if kind in ("Integer", "Enumeration"):
            return int(text)
        if kind == "Boolean":
            return text.strip() in ("true", "1")
        return text
    except ValueError:
        raise SspError(
            _where(name, typed), f"parameter {element.get('name')}: {text!r} is not a {kind}"
        ) from None


def read(path: Path) -> System:
    return parse(Path(path).read_bytes(), str(path))
