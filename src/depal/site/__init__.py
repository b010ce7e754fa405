"""A site of several cells on one MQTT broker (docs/site.md): the topics and payloads
(:mod:`depal.site.messages`) and a cell's link (:mod:`depal.site.link`, paho-mqtt)."""
