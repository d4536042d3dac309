# In-cluster clients: calor:50051 (any ready daemon).
apiVersion: v1
kind: Service
metadata:
  name: calor
spec:
  selector: {}
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
---
# One daemon by name: calor-0.calor-headless.<namespace>.svc.cluster.local:50051.
# A CFD job couples to the same daemon for its whole run, so it names one.
apiVersion: v1
kind: Service
metadata:
  name: calor-headless
spec:
  clusterIP: None
  selector: {}
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
