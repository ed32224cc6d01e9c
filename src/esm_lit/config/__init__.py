"""esm_lit.config: config schemas (ConfigStore) and the location of the Hydra config folder."""
from esm_lit.config.conf_dir import conf_dir, experiments
from esm_lit.config.schema import SCHEMAS, RunConfig, register_schemas
from esm_lit.config.resolvers import register_resolvers

register_resolvers()

__all__ = ["conf_dir", "experiments", "SCHEMAS", "RunConfig", "register_schemas", "register_resolvers"]
