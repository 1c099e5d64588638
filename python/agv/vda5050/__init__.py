"""VDA 5050 2.1.0 over MQTT: topics and their QoS, the official JSON schemas, and a Mosquitto
broker started with a password per client and an ACL per robot."""
