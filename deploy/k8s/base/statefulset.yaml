apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: calor
spec:
  serviceName: calor-headless
  replicas: 1
  podManagementPolicy: Parallel
  template:
    spec:
      # SIGTERM: health turns NOT_SERVING, running steps finish and every
      # domain is written to the volume; large domains take minutes.
      terminationGracePeriodSeconds: 300
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: calor
          image: calor:latest
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --listen=0.0.0.0:50051
            - --token-file=/etc/calor/auth/token
            - --state-dir=/var/lib/calor/domains
            - --batch-dir=/var/lib/calor/batch
            - --drain=5
            # Prometheus metrics (docs/operations.md): the `metrics` port.
            - --metrics=0.0.0.0:9464
            # Keep below the memory limit: domains are refused beyond it.
            - --max-memory=12884901888
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # Native gRPC probes (grpc.health.v1); they carry no token, which
          # the health service does not need.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 150
          readinessProbe:
            grpc:
              port: 50051
              service: calor.v1.CalorService
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 16Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          env:
            - name: RAYON_NUM_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: requests.cpu
                  divisor: "1"
          volumeMounts:
            - name: state
              mountPath: /var/lib/calor
            - name: auth
              mountPath: /etc/calor/auth
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: auth
          secret:
            secretName: calor-auth
            defaultMode: 0400
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: state
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 20Gi
